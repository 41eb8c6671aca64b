"""MuJoCo: the exported model of the robot, its checks against rabbit.Model, and the plant.

* `mjcf`: the MJCF text of a model file (`python -m rabbit.mujoco.mjcf FILE`) and `build`;
* `state`: MuJoCo's joint state and motor ctrl <-> rabbit's (q, dq) and u, foot measurements;
* `check`: mass matrix, gravity, forward dynamics and energy of the welded model;
* `check_contact`: the touchdown and single support on MuJoCo's contact vs the rigid model;
* `plant`: `run_mujoco`, the C core's controller walking the MuJoCo model
  (`python_loop`: the reference loop in Python; `plant_output`: its result, notes and
  provenance; `limits`: the contact judges' thresholds); `cloop` and `native`: the same
  loop in C against MuJoCo's C library.

The `mujoco` package is optional and imported on first use: importing this package or any
of its modules does not import it.
"""
