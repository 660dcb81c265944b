"""The simulation: references, the closed loop and its results.

It owns what a reference is and the bundled ones (:mod:`~powervalve.sim.references`, and
:mod:`~powervalve.sim.planned_reference`, which plans each move with
:mod:`powervalve.plan`), the closed loop (:mod:`~powervalve.sim.rollout`), the plants it
drives (:mod:`~powervalve.sim.plants`, :mod:`~powervalve.sim.mujoco_plant`), the
trajectory and its files (:mod:`~powervalve.sim.trajectory`, :mod:`~powervalve.sim.files`),
scenarios (:mod:`~powervalve.sim.scenario`, :mod:`~powervalve.sim.scenario_file`,
:mod:`~powervalve.sim.run`), the checks a run reports (:mod:`~powervalve.sim.checks`) and
its figures of merit (:mod:`~powervalve.sim.metrics`). It depends on
:mod:`powervalve.model`, :mod:`powervalve.valve` and :mod:`powervalve.plan`.
"""
