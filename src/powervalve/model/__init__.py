"""The model: an underactuated mechanism as Pinocchio sees it, and what the layers above
compute on it.

It owns the partitioned system (:mod:`~powervalve.model.system`: index sets, its own
``pin.Data``, eq. (7) in ``unactuated_response``), E_u and its reference posture
(:mod:`~powervalve.model.energy`, :mod:`~powervalve.model.equilibrium`), the blocks for
analysis (:mod:`~powervalve.model.analysis`), URDF loading and example-robot-data's robots
(:mod:`~powervalve.model.urdf`, :mod:`~powervalve.model.robots`), values given per joint by
name (:mod:`~powervalve.model.joint_values`), the actuators' limits
(:mod:`~powervalve.model.limits`), uncertainty boxes of link parameters
(:mod:`~powervalve.model.uncertainty`), small solves (:mod:`~powervalve.model.linalg`),
the isolating acceleration (:mod:`~powervalve.model.isolation`) and the fine grid
(:mod:`~powervalve.model.integrate`: RK4 on the manifold, held accelerations). It depends
on pin and numpy only.
"""
