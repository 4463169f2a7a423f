"""The compiled per-step kernels compute exactly what the families' numpy methods compute."""

import numpy as np
import pytest

from omopso_rl.evaluation import diverged
from omopso_rl.evaluation.kernels import INSTABILITY_WARNINGS
from omopso_rl.evaluation.mujoco_direct import direct_family
from omopso_rl.evaluation.physics import BatchPhysics, rne_post_constraint

# Every family with a kernel, and the 2-objective hopper (its other reward expression).
KERNEL_ENVIRONMENTS = [
    "mo-hopper-v5",
    "mo-hopper-2obj-v5",
    "mo-walker2d-v5",
    "mo-halfcheetah-v5",
    "mo-swimmer-v5",
]


def random_rows(family, n, rng):
    """States around the initial one, some far out (unhealthy), some not finite."""
    nq, nv = family.model.nq, family.model.nv
    scale = rng.choice([0.01, 0.5, 20.0], size=(n, 1))
    qpos = family.init_qpos + scale * rng.normal(size=(n, nq))
    qvel = scale * rng.normal(size=(n, nv)) * 10
    qpos[n // 5, 1] = np.nan
    qvel[n // 4, 0] = np.inf
    qvel[n // 3, -1] = np.nan
    return qpos, qvel


@pytest.mark.parametrize("env_id", KERNEL_ENVIRONMENTS)
def test_kernel_matches_the_numpy_family_bit_for_bit(env_id):
    family = direct_family(env_id)
    assert family.kernel is not None
    rng = np.random.default_rng(7)
    nsim = 60
    physics = BatchPhysics(family.model, nsim, 1, family.fields)
    qpos, qvel = random_rows(family, nsim, rng)
    physics.qpos[:] = qpos
    physics.qvel[:] = qvel
    rows = np.sort(rng.choice(nsim, size=40, replace=False)).astype(np.int32)
    ctrl = rng.uniform(-1, 1, (len(rows), family.model.nu)) * rng.choice([1e-3, 1, 30], (40, 1))
    x_before = rng.normal(size=nsim)
    # some rows flagged unstable by a warning counter past their reset baseline
    physics.warning[rows[::7], 4, 1] += 1

    fields = {"qpos": qpos[rows], "qvel": qvel[rows]}
    reward, terminated = family.reward(fields, x_before[rows], ctrl)
    reward = reward.astype(np.float64)
    obs = family.observe(fields)
    unstable = physics._warning_count(rows) > physics.after_reset[rows]
    expected_bad = diverged(obs, reward, unstable)

    after = x_before.copy()
    got_obs, got_reward, got_done, got_bad = family.kernel(
        *physics.kernel_inputs(), rows, ctrl, after, *family.kernel_parameters()
    )
    np.testing.assert_array_equal(got_obs, obs)
    np.testing.assert_array_equal(got_reward, reward)
    np.testing.assert_array_equal(got_done, terminated)
    np.testing.assert_array_equal(got_bad, expected_bad)
    assert got_bad.any() and not got_bad.all()
    if env_id.startswith(("mo-hopper", "mo-walker")):
        assert got_done.any() and not got_done.all()
    # the kernel hands each stepped row's x position on to the next step, and only theirs
    np.testing.assert_array_equal(after[rows], qpos[rows, 0])
    others = np.setdiff1d(np.arange(nsim), rows)
    np.testing.assert_array_equal(after[others], x_before[others])


def test_instability_warnings_are_mujocos_bad_state_warnings():
    import mujoco

    names = {mujoco.mjtWarning(w).name for w in INSTABILITY_WARNINGS}
    assert names == {"mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL"}


def test_contact_forces_called_holding_the_gil_are_the_bindings():
    import mujoco

    family = direct_family("mo-ant-v5")
    model, rng = family.model, np.random.default_rng(3)
    ours, theirs = mujoco.MjData(model), mujoco.MjData(model)
    for data in (ours, theirs):
        data.qpos[:] = family.init_qpos
    for _ in range(20):  # falling onto the floor: contact forces
        ctrl = rng.uniform(-1, 1, model.nu)
        for data in (ours, theirs):
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, nstep=family.frame_skip)
        rne_post_constraint(model, ours)
        mujoco.mj_rnePostConstraint(model, theirs)
        np.testing.assert_array_equal(ours.cfrc_ext, theirs.cfrc_ext)
    assert np.abs(ours.cfrc_ext).max() > 0
