"""Names the command line needs before the simulator loads (cheap to import)."""

# How `bench grasp --grasp` and `run_scripted_grasp` name the scripted grasps
# (benchmark.execution.scripted_grasps); "oracle" is their old name.
SCRIPTED_GRASP_NAMES: tuple[str, ...] = ("scripted", "oracle")
