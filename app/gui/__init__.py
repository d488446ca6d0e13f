"""The reposelab browser lab (viser). State lives in plain classes testable without a browser:

contacts     ContactsModel: pair parameters, measured ranges, rolling model, presets, card file
particles    ParticlesModel: template settings and build, quality report, mesh upload, mixtures
engine       PileRunner: starts, pauses, stops a lifting-cylinder run; LatestFrame mailbox,
             PileRecording (.npz record/replay)
engine_host  where the run executes: PileEngine (the loop), in a worker process of its own
             (the lab's) or a thread
calibration  PaperStages (the paper reproduced) and PipelineSession (doe.pipeline with an
             injected simulate), as StageView tables
teaching     the stages explained with the paper's numbers
tables, charts   markdown tables, Pareto chart, contour image, surface mesh
pile_view    the pile in the viser scene (instanced bodies, cylinder, plate, generatrix lines)
lab          ReposeLab: the viser panels and the GUI loop; start_lab()
overhead     measures how much the GUI slows the engine (reposelab bench gui)
"""
from app.gui.engine import PileRecording, PileRunner, PileSettings

__all__ = ["PileRecording", "PileRunner", "PileSettings", "start_lab", "ReposeLab"]


def __getattr__(name):  # viser is imported only when the lab itself is asked for
    if name in ("start_lab", "ReposeLab", "stop_lab"):
        from app.gui import lab
        return getattr(lab, name)
    raise AttributeError(name)
