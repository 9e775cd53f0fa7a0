"""Physics of n independent bodies in one MuJoCo model, with the COM-velocity perturbation.

The perturbation of thesis eq. 12, ``F = -gain * m * (vertical COM velocity)``, is a horizontal
(backward for a rising body) force at the whole-body COM. It depends on the state, so it is
recomputed every physics substep: ``mj_step1`` computes kinematics and velocities, the force is
distributed over the bodies in proportion to their mass through ``xfrc_applied`` (which acts at
each body's COM, so the resultant acts at the whole-body COM with no moment about it), then
``mj_step2`` integrates. All copies are handled by vectorised numpy between those two calls.

Foot support (``support="foot"``): the floor can only push, with its centre of
pressure between heel and toe tip, so the moment it exerts about the MTP pin lies in
``[-(toe - mtp) Fz, (mtp - heel) Fz]`` with ``Fz >= 0`` the vertical reaction. Every substep the
MTP torque is clipped to that interval, solved exactly (``Fz`` depends on the accelerations and
so on the MTP torque itself; see :func:`support_bounds`); ``Fz < 0`` (the feet would leave
the floor) and, with a ``friction`` coefficient, ``|Fx| > friction * Fz`` (they would slide) set
``lost_footing``, which the task scores as a failure. ``support="thesis"`` (the default for now)
is the thesis's pinned joint with only the fixed torque limit. ``backward_push=True`` makes the
push resist rising only (eq. 12 as printed also pushes a falling body forward).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.dynamics import GRAVITY, TILT_MAP, push_velocity
from squatsim.physics.model import TIMESTEP, build_model

SUPPORT_MODELS = ("foot", "thesis")
_JOINT_SIGNS = np.array([1.0, -1.0, 1.0])  # hinge axes +y, -y, +y: forward tilt per radian

#: the attributes :meth:`BatchedSquatSim._bind_views` makes: views into MuJoCo's data, rebuilt
#: after unpickling rather than pickled
_VIEWS = ("qpos", "qvel", "ctrl", "_segment_origin", "_segment_com", "_root_linvel",
          "_push_force", "_qfrc_passive", "_qfrc_bias", "_force")

_BAD_STATE = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
              mujoco.mjtWarning.mjWARN_BADQACC)


class BatchedSquatSim:
    """``n`` copies of a body stepped together; state arrays have a leading axis of size n."""

    def __init__(
        self,
        n: int = 1,
        body: BodyModel = REFERENCE_BODY,
        *,
        frame_skip: int = 10,
        perturbation_gain: float = 30.0,
        timestep: float = TIMESTEP,
        joint_damping: float = 0.0,
        support: str = "foot",
        friction: float | None = None,
        backward_push: bool = True,
        visual: bool | None = None,
    ) -> None:
        if frame_skip < 1:
            raise ValueError(f"frame_skip must be >= 1, got {frame_skip}")
        if support not in SUPPORT_MODELS:
            raise ValueError(f"support must be one of {SUPPORT_MODELS}, got {support!r}")
        if not np.isfinite(perturbation_gain):
            raise ValueError(f"perturbation_gain must be finite, got {perturbation_gain}")
        self.n, self.body, self.frame_skip, self.support = n, body, frame_skip, support
        if friction is not None and not friction > 0:
            raise ValueError(f"friction must be positive or None, got {friction}")
        self.perturbation_gain = float(perturbation_gain)
        self.friction, self.backward_push = friction, bool(backward_push)
        # the drawing's geoms only where the simulator can be rendered (by default one body: a
        # single env renders, a vector env never does); without them a step costs less
        self.visual = n == 1 if visual is None else bool(visual)
        self.model = build_model(body, n, visual=self.visual, timestep=timestep,
                                 joint_damping=joint_damping)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.nq = 3
        self.roots = np.array([b for b in range(1, m.nbody) if m.body_parentid[b] == 0
                               and m.body_mocapid[b] < 0])
        # bodies of copy i are roots[i], roots[i]+1, roots[i]+2 (built in order)
        self.body_ids = self.roots[:, None] + np.arange(3)[None, :]
        self.mass_fraction = m.body_mass[self.body_ids] / body.mass
        self.head_site = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE,
                                   ("" if n == 1 else f"b{i}_") + "head_top") for i in range(n)])
        self.perturbation = np.zeros(n)
        # foot support: subtree masses of the three segments, and the read-outs of the last substep
        masses = m.body_mass[self.body_ids]
        self._chain_mass = float(masses[0].sum())
        self._subtree_mass = np.cumsum(masses[:, ::-1], axis=1)[:, ::-1]
        self._gear = m.actuator_gear[:, 0].reshape(n, 3)
        if not np.array_equal(self.body_ids.ravel(), self.roots[0] + np.arange(3 * n)):
            raise RuntimeError("build_model: a copy's bodies are not in order")
        self._weight = _JOINT_SIGNS * self._subtree_mass / self._chain_mass
        self._neg_weight = -self._weight
        self._tilt_map_t = np.array(TILT_MAP).T
        # the centripetal COM acceleration is -sum_k rate_k^2 link_k / chain, with segment k's
        # link vector m_k rel_k - m_(k+1) rel_(k+1) (m: subtree masses, rel: COM from joint):
        # as a map from the squared tilt rates to each segment's weight on its rel
        sub = self._subtree_mass[0]
        links = np.diag(sub) - np.diag(sub[1:], 1)
        self._centripetal_map = -links / self._chain_mass
        self._limit = self._gear[:, 0].copy()
        self._neg_limit = -self._limit
        self._slack_now = np.empty((n, 3))  # one substep's support slack, before the minimum
        self._torque = np.zeros((n, 3))  # the joints' torques (the MTP's is the floor's)
        # the mass matrix's right-hand sides: the forces, then unit MTP torques; the solutions
        self._rhs = np.zeros((2, m.nv))
        self._rhs[1, 0::3] = 1.0
        self._qacc = np.empty((2, m.nv))
        self.ground_force = np.full(n, np.nan)  # vertical reaction Fz (N)
        self.cop = np.full(n, np.nan)  # centre of pressure, m ahead of the MTP joint
        self.shear = np.full(n, np.nan)  # horizontal reaction Fx (N, forward positive)
        # the foot left the floor (Fz < 0) or slid (|Fx| > friction * Fz) in the last step
        self.lost_footing = np.zeros(n, dtype=bool)
        # the least slack of the support's three limits over the last step's substeps: the
        # heel's and the toe's (N m of MTP torque left before the COP reaches that edge) and
        # the load (Fz, N); what a stochastic solver backs its constraints off by (foot only)
        self.support_slack = np.full((n, 3), np.nan)
        # the normalised torques each joint delivered in the last step (the MTP's mean over the
        # substeps after the support's clip; the others as commanded, noise included)
        self.delivered = np.zeros((n, 3))
        self.diverged_steps = 0  # steps in which some copy blew up (MuJoCo's counts are reset)
        self._bind_views()
        self.forward()

    def _bind_views(self) -> None:
        """(n, 3) views into MuJoCo's state arrays (rebuilt after unpickling)."""
        self.qpos = self.data.qpos.reshape(self.n, 3)
        self.qvel = self.data.qvel.reshape(self.n, 3)
        self.ctrl = self.data.ctrl.reshape(self.n, 3)
        d, n, first = self.data, self.n, int(self.roots[0])
        # copy i's bodies are first + 3i .. first + 3i + 2 (build_model's order): views of them
        rows = slice(first, first + 3 * n)
        self._segment_origin = d.xpos[rows].reshape(n, 3, 3)[..., ::2]
        self._segment_com = d.subtree_com[rows].reshape(n, 3, 3)[..., ::2]
        self._root_linvel = d.subtree_linvel[rows].reshape(n, 3, 3)[:, 0]
        self._push_force = d.xfrc_applied[rows].reshape(n, 3, 6)[..., 0]
        self._qfrc_passive = d.qfrc_passive.reshape(n, 3)
        self._qfrc_bias = d.qfrc_bias.reshape(n, 3)
        self._force = self._rhs[0].reshape(n, 3)  # the forces' right-hand side, written in place

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for view in _VIEWS:
            del state[view]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

    @property
    def dt(self) -> float:
        """Duration of one :meth:`step` (s)."""
        return self.model.opt.timestep * self.frame_skip

    def forward(self) -> None:
        """Recompute positions/velocities derived quantities for the current state."""
        mujoco.mj_step1(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)

    def set_state(self, index: np.ndarray | int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Set joint angles/velocities of some copies; call :meth:`forward` afterwards."""
        self.qpos[index] = qpos
        self.qvel[index] = qvel

    def _apply_perturbation(self) -> None:
        vy = push_velocity(self._root_linvel[:, 2], self.backward_push)
        force = -self.perturbation_gain * self.body.mass * vy
        self.perturbation[:] = force
        np.multiply(force[:, None], self.mass_fraction, out=self._push_force)

    def step(self, action: np.ndarray) -> np.ndarray:
        """Hold normalised torques ``action`` (n, 3) in [-1, 1] for ``frame_skip`` substeps.

        Returns a boolean array marking copies whose state diverged (non-finite). MuJoCo resets
        the whole model when any state blows up; the step is then redone from the saved state
        with the diverging copies found by bisection and parked, so only they are marked and
        every other copy's step is exactly what it would have been alone.
        """
        self.ctrl[:] = action
        diverged = ~(np.isfinite(self.qpos).all(1) & np.isfinite(self.qvel).all(1))
        if diverged.any():
            return diverged
        start = (self.qpos.copy(), self.qvel.copy(), self.data.time)
        if self._substeps():
            self.diverged_steps += 1
            diverged = self._isolate(np.array(action, dtype=float), start)
        return diverged

    def _substeps(self) -> bool:
        """Integrate ``frame_skip`` substeps; True if MuJoCo reported a bad state (and reset)."""
        m, d = self.model, self.data
        # MuJoCo's reset clears the warning statistics before it counts the warning, so a
        # count compared with an earlier count misses every blow-up after the first: start at 0
        for k in _BAD_STATE:
            d.warning[k].number = 0
        desired_mtp = self.ctrl[:, 0].copy()
        demand = desired_mtp * self._gear[:, 0]  # the MTP torque asked for (N m)
        np.multiply(self._gear[:, 1:], self.ctrl[:, 1:], out=self._torque[:, 1:])  # held
        self.lost_footing[:] = False
        self.support_slack[:] = np.inf
        self.delivered[:] = self.ctrl
        if self.support == "foot":
            self.delivered[:, 0] = 0.0  # summed over the substeps by _apply_support
        with np.errstate(divide="ignore", invalid="ignore"):  # the support's bounds and COP
            for k in range(self.frame_skip):
                self._apply_perturbation()
                self._apply_support(demand, last=k == self.frame_skip - 1)
                mujoco.mj_step2(m, d)
                mujoco.mj_step1(m, d)
                mujoco.mj_subtreeVel(m, d)
        if self.support == "foot":
            self.ctrl[:, 0] = desired_mtp
            self.delivered[:, 0] /= self.frame_skip
        return any(d.warning[k].number for k in _BAD_STATE)

    def _apply_support(self, demand: np.ndarray, last: bool = True) -> None:
        """Clip the MTP torque ``demand`` (N m; the knee's and hip's held in ``_torque``) to what
        the foot can deliver in this state (see module doc); the read-outs only the step's
        ``last`` substep leaves (shear without friction, the centre of pressure) are computed
        there alone. Written for few numpy calls: at 64 bodies each costs more than its
        arithmetic."""
        if self.support != "foot":
            return
        chain = self._chain_mass
        rel = self._segment_com - self._segment_origin  # (n, 3, 2): segment COMs from joints (x, z)
        # weight * rel: d(COM z)/dq is -weight * rel_x, d(COM x)/dq is weight * rel_z
        weighted = self._weight[..., None] * rel
        jac_x = weighted[..., 1]
        # COM acceleration at zero joint acceleration (centripetal): the squared tilt rates
        # weigh each segment's COM offset (the sum over the link vectors rearranged)
        centripetal = np.square(self.qvel @ self._tilt_map_t) @ self._centripetal_map  # (n, 3)
        push = self.perturbation * (chain / self.body.mass)
        force = self._force
        np.multiply(jac_x, push[:, None], out=force)
        force += self._torque
        force += self._qfrc_passive
        force -= self._qfrc_bias
        mujoco.mj_solveM(self.model, self.data, self._qacc, self._rhs)
        qacc = self._qacc.reshape(2, self.n, 3)
        # Fz = chain (g + centripetal z - sum weight rel_x qacc), qacc linear in the MTP torque
        vertical = np.einsum("nj,nj->n", centripetal, rel[..., 1])
        along = np.einsum("nj,knj->kn", weighted[..., 0], qacc)  # (2, n): forces, unit MTP
        fz0 = chain * (GRAVITY + vertical - along[0])
        dfz = -chain * along[1]
        low, high = _support_bounds(fz0, dfz, self.body.heel_x, self.body.toe_x)
        tau = np.minimum(np.maximum(demand, np.maximum(low, self._neg_limit)),
                         np.minimum(high, self._limit))
        mtp = tau / self._limit
        self.ctrl[:, 0] = mtp
        self.delivered[:, 0] += mtp
        self.ground_force = fz0 + dfz * tau
        slack = self._slack_now
        np.subtract(high, demand, out=slack[:, 0])
        np.subtract(demand, low, out=slack[:, 1])
        slack[:, 2] = self.ground_force
        np.minimum(self.support_slack, slack, out=self.support_slack)
        self.lost_footing |= self.ground_force < 0
        if self.friction is not None or last:
            acc_x = np.einsum("nj,nj->n", centripetal, rel[..., 0]) + np.einsum(
                "nj,nj->n", jac_x, qacc[0] + qacc[1] * tau[:, None])
            self.shear = chain * acc_x - push
        if self.friction is not None:
            self.lost_footing |= np.abs(self.shear) > self.friction * self.ground_force
        if last:
            self.cop = np.where(self.ground_force > 0, -tau / self.ground_force, np.nan)

    def _isolate(self, action: np.ndarray, start: tuple) -> np.ndarray:
        """The copies that blow up in this step (bodies are independent, so a set that blows up
        has a culprit in one of its halves); the others are left stepped, the culprits parked."""
        bad = np.zeros(self.n, dtype=bool)
        while True:
            suspects = np.flatnonzero(~bad)
            while len(suspects) > 1:
                half = suspects[: len(suspects) // 2]
                active = np.zeros(self.n, dtype=bool)
                active[half] = True
                suspects = half if self._replay(action, start, active) \
                    else suspects[len(suspects) // 2:]
            bad[suspects] = True
            if bad.all() or not self._replay(action, start, ~bad):
                return bad

    def _replay(self, action: np.ndarray, start: tuple, active: np.ndarray) -> bool:
        """Redo the step from ``start`` with the inactive copies parked (at rest, no torque);
        True if it blew up again. MuJoCo's warning printout is muted for these replays."""
        qpos, qvel, time = start
        self.qpos[:], self.qvel[:] = qpos, qvel
        self.qvel[~active] = 0.0
        self.ctrl[:] = np.where(active[:, None], action, 0.0)
        self.data.time = time
        self.forward()
        printer = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(lambda message: None)
        try:
            return self._substeps()
        finally:
            mujoco.set_mju_user_warning(printer)

    # -- read-outs for the current state (valid after forward/step) --------------------------
    @property
    def com(self) -> np.ndarray:
        """Whole-body COM (x forward, height) of each copy relative to its MTP joint, (n, 2)."""
        c = self.data.subtree_com[self.roots]
        return np.stack([c[:, 0], c[:, 2]], axis=1)

    @property
    def com_velocity(self) -> np.ndarray:
        """Whole-body COM velocity (x, height rate), (n, 2)."""
        v = self.data.subtree_linvel[self.roots]
        return np.stack([v[:, 0], v[:, 2]], axis=1)

    @property
    def head_height(self) -> np.ndarray:
        return self.data.site_xpos[self.head_site, 2].copy()

    @property
    def torque(self) -> np.ndarray:
        """Applied joint torques (N m, flexion/forward positive), (n, 3)."""
        return self.data.qfrc_actuator.reshape(self.n, 3).copy()

    def energy(self) -> float:
        """Total mechanical energy of the whole model (J): potential + kinetic."""
        return float(self.data.energy[0] + self.data.energy[1])


def support_bounds(fz0, dfz, heel_x: float, toe_x: float, where: Callable = np.where) -> tuple:
    """MTP torques ``[low, high]`` a foot can deliver when ``Fz = fz0 + dfz * tau``.

    The floor's moment about the pin is ``-p Fz`` for a centre of pressure ``p`` (m ahead of the
    MTP) in ``[heel_x, toe_x]``, so ``-toe_x Fz <= tau <= -heel_x Fz``; both ends are solved for
    ``tau``. Where no torque keeps ``Fz >= 0`` (the body would leave the floor) both are 0.
    Works on numpy arrays and, with ``where=torch.where``, on torch tensors (the policy's).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return _support_bounds(fz0, dfz, heel_x, toe_x, where)


def _support_bounds(fz0, dfz, heel_x: float, toe_x: float, where: Callable = np.where) -> tuple:
    """:func:`support_bounds` without its floating-point error state (the caller's)."""
    high = -heel_x * fz0 / (1.0 + heel_x * dfz)
    low = -toe_x * fz0 / (1.0 + toe_x * dfz)
    possible = low <= high
    if possible.all():  # the common case: no masking
        return low, high
    return where(possible, low, 0.0), where(possible, high, 0.0)
