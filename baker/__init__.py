"""crackbake's baker: loading, unwrapping, baking, export and the command line.

Only the simulation preview (``baker.sim_demo``) exists so far.
"""
