"""The parts of a run around the C core: the hybrid integrator's options and gains
(`options`), the records of a run (`records`) and what a run reports while it walks
(`progress`)."""
