"""Commands for the robot's implicit PD actuators: a joint trajectory player
and gravity compensation.

The plant's arm and finger actuators carry PD gains (set in the station
before ``Finalize``), so the plant itself tracks ``[q_d, v_d]`` on its
desired-state port; :class:`GravityCompensation` feeds the actuation port
with the torques that hold the robot up against gravity.

The station uses Drake's C++ ``TrajectorySource`` and ``InverseDynamics``
(gravity compensation) for the same commands (these Python systems, run at
every time step, would cost about 9 % of a trial); they are here for a
diagram of your own, and the tests check that both give the same commands.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem
from pydrake.trajectories import PiecewisePolynomial


def hold_trajectory(q: np.ndarray) -> PiecewisePolynomial:
    """A trajectory that stays at ``q`` (n,) forever."""
    return PiecewisePolynomial(np.asarray(q, dtype=float).reshape(-1, 1))


class JointTrajectoryPlayer(LeafSystem):
    """Plays a joint trajectory as the desired state of PD actuators.

    The trajectory is a parameter, so each trial sets its own on its
    context (:meth:`set_trajectory`) without rebuilding the diagram; before
    its start and after its end it holds the end points.

    Output ports:
      - ``desired_state`` (vector of 2 n: ``[q_d, v_d]`` in actuator order)
    """

    def __init__(self, q_default: np.ndarray) -> None:
        super().__init__()
        self._n = len(q_default)
        self._trajectory_index = self.DeclareAbstractParameter(
            AbstractValue.Make(hold_trajectory(q_default))
        )
        self.DeclareVectorOutputPort("desired_state", 2 * self._n, self._calc_desired_state)

    def set_trajectory(self, context: Context, trajectory: PiecewisePolynomial) -> None:
        if trajectory.rows() != self._n:
            raise ValueError(f"the trajectory has {trajectory.rows()} rows; expected {self._n}")
        context.get_mutable_abstract_parameter(self._trajectory_index).set_value(trajectory)

    def trajectory(self, context: Context) -> PiecewisePolynomial:
        return context.get_abstract_parameter(self._trajectory_index).get_value()

    def _calc_desired_state(self, context: Context, output: BasicVector) -> None:
        trajectory = self.trajectory(context)
        t = min(max(context.get_time(), trajectory.start_time()), trajectory.end_time())
        q = trajectory.value(t)[:, 0]
        inside = trajectory.start_time() < context.get_time() < trajectory.end_time()
        v = trajectory.EvalDerivative(t, 1)[:, 0] if inside else np.zeros(self._n)
        output.SetFromVector(np.concatenate([q, v]))


class GravityCompensation(LeafSystem):
    """Actuation that cancels gravity on the robot, from a robot-only plant.

    ``controller_plant`` holds the robot alone (its positions and
    velocities in the same order as the robot's state in the simulated
    plant, and one actuator per joint).

    Input ports:
      - ``robot_state`` (vector of 2 n: the robot's ``[q, v]``)

    Output ports:
      - ``actuation`` (vector of n: torques [N m] and forces [N])
    """

    def __init__(self, controller_plant: MultibodyPlant) -> None:
        super().__init__()
        self._plant = controller_plant
        self._plant_context = controller_plant.CreateDefaultContext()
        n = controller_plant.num_positions()
        if controller_plant.num_actuators() != n or controller_plant.num_velocities() != n:
            raise ValueError("the controller plant needs one actuator per joint")
        self._B_inverse = np.linalg.pinv(controller_plant.MakeActuationMatrix())
        self._state_port = self.DeclareVectorInputPort("robot_state", 2 * n)
        self.DeclareVectorOutputPort("actuation", n, self._calc_actuation)

    def _calc_actuation(self, context: Context, output: BasicVector) -> None:
        state = self._state_port.Eval(context)
        self._plant.SetPositionsAndVelocities(self._plant_context, state)
        tau_g = self._plant.CalcGravityGeneralizedForces(self._plant_context)
        output.SetFromVector(-self._B_inverse @ tau_g)
