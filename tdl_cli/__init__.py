"""The `tdl` command line: a thin layer over tdl_core, the generator, the runtime and the simulator."""
