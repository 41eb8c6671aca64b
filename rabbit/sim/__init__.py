"""The parts of a run around the C core: the hybrid integrator's options and gains
(`options`), the records of a run (`records`), what a run reports while it walks
(`progress`), and the low level commanded from Python (tests and research): its building
blocks as single C calls (`low_level`), the HZD orbit's start state (`orbit_start`) and a
run in the C core with an external high level (`commanded`)."""
