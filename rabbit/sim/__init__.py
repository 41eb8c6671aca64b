"""The parts of the hybrid integrator (rabbit.hybrid): its options and gains (`options`),
and the records of a run (`records`)."""
