import json, sys
d = json.load(sys.stdin)
print(f"{d['particle_steps_per_s']/1e6:.3f} M/s builds {d['neighbour_builds']} contacts {d['contacts_per_particle']:.3f}")
