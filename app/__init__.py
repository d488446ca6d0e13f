"""reposelab's user-facing layer: the viser browser lab and the `reposelab` CLI.

It drives `shapes`, `dem` and `doe` and shows what they return; it computes nothing itself.
"""
