"""The one-jit training loop on tiny configs: update schedule, episode log, chunking, ships, vmap, config.

The expected number of gradient updates is recomputed by a plain-Python simulation of the schedule
(one update per ``update_every`` training env steps over all ships at the end of each 10-step block,
plus one per finished training episode, banked and paid every ``EXTRA_UPDATE_BLOCKS`` blocks and when
the run ends; dropped while the buffer holds fewer than a batch), driven only by the episode lengths
the run logged. Each config is compiled once per module.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from maritime_jax.training import config as C
from maritime_jax.training.runs import episode_log
from maritime_jax.training.loop import BLOCK_STEPS, EXTRA_UPDATE_BLOCKS, make_train

BASE = C.TrainConfig(episodes=30, pd_episodes=15, buffer_size=5000, batch_size=32)
MULTI = BASE.replace(episodes=24, pd_episodes=12, num_envs=4)
KEY = jax.random.PRNGKey(7)


@pytest.fixture(scope="module")
def base():
    init, run_blocks, train = make_train(BASE)
    hp = C.hyperparams(BASE)
    train_c = jax.jit(train).lower(KEY, hp).compile()
    ts = jax.block_until_ready(train_c(KEY, hp))
    return dict(init=init, run_blocks=run_blocks, train=train, train_c=train_c, hp=hp, ts=ts)


@pytest.fixture(scope="module")
def multi():
    _, _, train = make_train(MULTI)
    hp = C.hyperparams(MULTI)
    return jax.block_until_ready(jax.jit(train)(KEY, hp))


def simulate_schedule(cfg, lengths, warmup_len):
    """Replay the update schedule from the logged episode lengths (ids 0..E-1) and the warm-up length.

    Returns ``(updates, env_steps_at_end[id], updates_during[id])``.
    """
    n, E = cfg.num_envs, cfg.episodes
    assert cfg.random_episodes == 1

    def length(ep):
        return warmup_len if ep < 0 else (int(lengths[ep]) if ep < E else math.inf)

    ship_ep = [-1 + i for i in range(n)]
    remaining = [length(e) for e in ship_ep]
    next_id = -1 + n
    credit = pending = stored = updates = completed = env_steps = blocks = 0
    steps_at_end = np.zeros(E, int)
    upd_at_start = {e: 0 for e in ship_ep}
    upd_during = np.zeros(E, int)
    while completed < E:
        for _ in range(BLOCK_STEPS):
            finished = []
            for i in range(n):
                ep = ship_ep[i]
                if ep < E:
                    stored = min(stored + 1, cfg.buffer_size)
                if 0 <= ep < E:
                    credit += 1
                    env_steps += 1
                remaining[i] -= 1
                if remaining[i] == 0:
                    finished.append(i)
            for i in finished:  # new ids in ship order
                ep = ship_ep[i]
                if 0 <= ep < E:
                    completed += 1
                    pending += 1
                    steps_at_end[ep] = env_steps
                    upd_during[ep] = updates - upd_at_start[ep]
                ship_ep[i] = next_id
                upd_at_start[next_id] = updates
                remaining[i] = length(next_id)
                next_id += 1
        n_reg = credit // cfg.update_every
        credit -= n_reg * cfg.update_every
        blocks += 1
        # Episode-end updates are banked and paid every EXTRA_UPDATE_BLOCKS blocks and when the run ends.
        extra = pending if (blocks % EXTRA_UPDATE_BLOCKS == 0 or completed >= E) else 0
        if stored >= cfg.batch_size:
            updates += n_reg + extra
        pending -= extra
    return updates, steps_at_end, upd_during


def check_run(cfg, ts):
    cols = episode_log(ts)
    E = cfg.episodes
    np.testing.assert_array_equal(cols["episode"], np.arange(E))  # every episode exactly once, by id
    log = np.asarray(ts.log)
    np.testing.assert_array_equal(log[:, ts.log_fields.index("done")], 1.0)
    lengths = cols["length"].astype(int)
    assert np.all((lengths >= 1) & (lengths <= cfg.max_steps))
    assert int(ts.completed) == E and int(ts.env_steps) == lengths.sum()
    warmup_len = int(ts.buffer.size) - int(ts.env_steps)  # the one random episode (buffer did not wrap)
    assert 1 <= warmup_len <= cfg.max_steps and int(ts.buffer.size) < cfg.buffer_size
    updates, steps_at_end, upd_during = simulate_schedule(cfg, lengths, warmup_len)
    assert int(ts.agent.updates) == updates
    np.testing.assert_array_equal(cols["env_steps"].astype(int), steps_at_end)
    # Per-episode mean losses exist exactly for episodes during which updates ran.
    has_loss = np.isfinite(cols["critic_loss"])
    np.testing.assert_array_equal(has_loss, upd_during > 0)
    np.testing.assert_array_equal(np.isfinite(cols["actor_loss"]), upd_during > 0)
    assert has_loss[-1]
    # Behaviour: the expert flies ids < pd_episodes, the learner the rest.
    np.testing.assert_array_equal(cols["expert"], (np.arange(E) < cfg.pd_episodes).astype(float))
    np.testing.assert_array_equal(cols["return"], 100.0 * cols["success"])  # +100 once, on reaching
    return cols, updates


# ----------------------------------------------------------------------------- schedule and log


def test_update_count_and_log_single_ship(base):
    cols, updates = check_run(BASE, base["ts"])
    assert np.all(np.diff(cols["env_steps"]) > 0)  # one ship: episodes end in id order
    expert = cols["expert"] > 0
    assert cols["success"][expert].mean() >= 0.9  # the LOS-PD expert reaches its destinations
    # Sanity of the magnitude: ~ one per 10 steps plus one per episode.
    total = int(base["ts"].env_steps)
    assert total // 10 - 5 <= updates <= total // 10 + BASE.episodes + 1


def test_update_count_and_log_four_ships(multi):
    cols, updates = check_run(MULTI, multi)
    assert int(multi.next_episode) >= MULTI.episodes + MULTI.num_envs - 1
    expert = cols["expert"] > 0
    assert cols["success"][expert].mean() >= 0.9


# ----------------------------------------------------------------------------- chunking


@pytest.fixture(scope="module")
def chunked(base):
    ts0 = jax.jit(base["init"])(KEY, base["hp"])
    return ts0, jax.jit(base["run_blocks"]).lower(ts0, base["hp"], jnp.int32(1)).compile()


def _los_pd_action(obs, kp=4.0, kd=2.0, lookahead=2.0):
    """The spec's LOS-PD command in [-1, 1] units, in float64 numpy (independent of guidance.py)."""
    e, chi, d, r = (obs[:, i].astype(np.float64) for i in range(4))
    eps = chi + np.arctan2(e, lookahead) - np.arctan2(e, np.sqrt(d * d + e * e))
    return np.clip(-kp * eps - kd * r, -np.radians(35), np.radians(35)) / np.radians(35)


@pytest.mark.parametrize("noise", [0.3, 0.0])
def test_expert_rows_fly_noisy_commands_with_clean_labels(base, noise):
    """Expert episodes store the clean LOS-PD command as the label and fly it plus N(0, expert_noise_std)."""
    assert BASE.expert_noise_std == 0.3
    ts = base["ts"] if noise == 0.3 else jax.block_until_ready(
        base["train_c"](KEY, C.hyperparams(BASE, expert_noise_std=noise)))
    n = int(ts.buffer.size)
    rows = np.asarray(ts.buffer.data[:n])
    lengths = episode_log(ts)["length"].astype(int)
    warm = n - int(ts.env_steps)  # the random warm-up episode comes first (one ship, no wrap)
    ex = rows[warm: warm + lengths[:BASE.pd_episodes].sum()]
    obs, act, label = ex[:, :4], ex[:, 4], ex[:, 11]
    np.testing.assert_allclose(label, _los_pd_action(obs), atol=2e-4)
    res = act - label
    if noise == 0.0:
        np.testing.assert_array_equal(act, label)
        return
    assert np.all(np.abs(act) <= 1.0) and np.mean(res[np.abs(label) < 1] != 0) > 0.99
    # Where |label| <= 0.5, clipping only touches residuals beyond 0.5, so the share beyond one sigma
    # (0.3 rad = 0.491 in action units) is the normal's 31.7 %.
    sigma = noise / np.radians(35)
    small = np.abs(label) <= 0.5
    assert small.sum() > 300
    frac = np.mean(np.abs(res[small]) > sigma)
    assert abs(frac - 0.317) < 0.08, frac
    # The learner's episodes carry labels too (every visited state is relabelled).
    ln = rows[warm + lengths[:BASE.pd_episodes].sum():]
    np.testing.assert_allclose(ln[:, 11], _los_pd_action(ln[:, :4]), atol=2e-4)


@pytest.mark.parametrize("chunk", [1, 4, 9])
def test_chunked_run_blocks_equals_train_bit_for_bit(base, chunked, chunk):
    ts0, rb = chunked
    ts, calls = ts0, 0
    while int(ts.completed) < BASE.episodes:
        ts = rb(ts, base["hp"], jnp.int32(chunk))
        calls += 1
    ref = base["ts"]
    la, lb = jax.tree_util.tree_leaves(ts), jax.tree_util.tree_leaves(ref)
    assert len(la) == len(lb)
    for a, b in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # NaNs compare equal
    blocks = int(np.ceil(int(ref.env_steps) / BLOCK_STEPS))  # at least this many blocks were run
    assert calls >= blocks / chunk


def test_run_blocks_stops_when_done_and_respects_max_blocks(base, chunked):
    ts0, rb = chunked
    hp = base["hp"]
    ts1 = rb(ts0, hp, jnp.int32(3))
    # Exactly 3 blocks of one ship: 30 vector steps (stored rows = steps while no episode is idle).
    assert int(ts1.buffer.size) == 3 * BLOCK_STEPS
    done = base["ts"]
    again = rb(done, hp, jnp.int32(5))  # a finished run does not move
    for a, b in zip(jax.tree_util.tree_leaves(again), jax.tree_util.tree_leaves(done)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


# ----------------------------------------------------------------------------- ablation and vmap


@pytest.fixture(scope="module")
def ablation(base):
    hp0 = C.hyperparams(BASE, pd_episodes=0)  # pd_episodes is traced: same compiled program
    return hp0, jax.block_until_ready(base["train_c"](jax.random.PRNGKey(8), hp0))


def test_no_expert_ablation_runs(ablation):
    hp0, ts = ablation
    cfg0 = BASE.replace(pd_episodes=0)
    cols, _ = check_run(cfg0, ts)
    assert not cols["expert"].any()


@pytest.fixture(scope="module")
def vmapped(base):
    return jax.jit(jax.vmap(base["train"]))


def _stack(*trees):
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *trees)


def _member(tree, i):
    return jax.tree_util.tree_map(lambda a: a[i], tree)


def test_vmap_over_seeds_equals_separate_runs(base, vmapped):
    """Two seeds (one with the expert, one the ablation) in one vmapped call == two separate runs.

    With the paper's learning rates the two agree to float rounding only until Adam amplifies it
    (a gradient within rounding of zero flips the sign of an lr-sized step; measured: 1e-8 after the
    first updates, 1e-4 within ~30), so the element-wise comparison uses tiny learning rates, where
    a flipped step is harmless; the paper-rate run checks what float noise cannot move. The learner's
    closed loop (actor + ship) still amplifies ulp differences of the batched matmuls along an
    episode: measured up to 5e-4 on a few late buffer rows (20 of 60,000 values), hence atol 2e-3;
    another seed or config moves them by O(0.1-1).
    """
    keys = jnp.stack([KEY, jax.random.PRNGKey(8)])
    slow = dict(actor_lr=1e-7, critic_lr=1e-7)
    hp_a, hp_b = C.hyperparams(BASE, **slow), C.hyperparams(BASE, pd_episodes=0, **slow)
    both = jax.block_until_ready(vmapped(keys, _stack(hp_a, hp_b)))
    refs = [base["train_c"](keys[0], hp_a), base["train_c"](keys[1], hp_b)]
    for i, ref in enumerate(refs):
        member = _member(both, i)
        for a, b in zip(jax.tree_util.tree_leaves(member), jax.tree_util.tree_leaves(ref)):
            a, b = np.asarray(a), np.asarray(b)
            if np.issubdtype(a.dtype, np.floating):
                np.testing.assert_allclose(a, b, rtol=1e-4, atol=2e-3)
            else:
                np.testing.assert_array_equal(a, b)
        check_run(BASE.replace(pd_episodes=[15, 0][i]), member)
    assert not np.array_equal(np.asarray(both.log[0]), np.asarray(both.log[1]))  # members differ


def test_vmap_at_paper_rates(base, ablation, vmapped):
    hp0, ts_ablation = ablation
    keys = jnp.stack([KEY, jax.random.PRNGKey(8)])
    both = jax.block_until_ready(vmapped(keys, _stack(base["hp"], hp0)))
    for i, (cfg, ref) in enumerate(((BASE, base["ts"]), (BASE.replace(pd_episodes=0), ts_ablation))):
        member = _member(both, i)
        check_run(cfg, member)
        a, b = episode_log(member), episode_log(ref)
        for col in ("episode", "expert", "done"):
            np.testing.assert_array_equal(a[col], b[col])
        pd = a["expert"] > 0  # expert episodes do not depend on the actor: same flights
        np.testing.assert_array_equal(a["length"][pd], b["length"][pd])
        np.testing.assert_array_equal(a["success"][pd], b["success"][pd])
    # Members are independent: replacing member 1 leaves member 0 bit-for-bit unchanged.
    other = jax.block_until_ready(vmapped(jnp.stack([KEY, jax.random.PRNGKey(99)]),
                                          _stack(base["hp"], C.hyperparams(BASE, pd_episodes=3))))
    for a, b in zip(jax.tree_util.tree_leaves(_member(other, 0)), jax.tree_util.tree_leaves(_member(both, 0))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


# ----------------------------------------------------------------------------- config validation


@pytest.mark.parametrize("changes, fragment", [
    (dict(episodes=-5), "episodes must be an integer in [1, 10000000] episodes, got -5"),
    (dict(episodes=0), "episodes must be an integer in [1, 10000000] episodes, got 0"),
    (dict(pd_episodes=-1), "pd_episodes must be an integer in [0, episodes] episodes, got -1"),
    (dict(episodes=10, pd_episodes=11), "pd_episodes (11) must not exceed episodes (10)"),
    (dict(batch_size=256, buffer_size=100), "batch_size (256) must not exceed buffer_size (100)"),
    (dict(gamma=1.0), "gamma must be in [0, 1)"),
    (dict(tau=1.5), "tau must be in (0, 1]"),
    (dict(actor_lr=-1e-3), "actor_lr must be in (0, 1] per update, got -0.001"),
    (dict(actor_hidden=()), "actor_hidden must be a non-empty tuple"),
    (dict(critic_loss="l1"), "critic_loss must be one of huber, mse, got 'l1'"),
    (dict(expert="mpc"), "expert must be one of los, ilos"),
    (dict(num_envs=2.5), "num_envs expects int (32-bit), got 2.5"),
    (dict(episodes=True), "episodes expects int (32-bit), got True"),
])
def test_config_validation_messages(changes, fragment):
    with pytest.raises(ValueError) as e:
        C.TrainConfig(**changes)
    assert fragment in str(e.value)


def test_from_dict_rejects_unknown_fields_and_round_trips():
    with pytest.raises(ValueError, match=r"unknown config field\(s\) bogus, zeta; valid fields: episodes, "):
        C.from_dict({"episodes": 10, "zeta": 1, "bogus": 2})
    cfg = BASE.replace(actor_hidden=(32, 16), seed=3)
    back = C.from_dict(json.loads(cfg.to_json()))  # JSON turns tuples into lists
    assert back == cfg and back.actor_hidden == (32, 16)
    with pytest.raises(ValueError, match="pd_episodes"):
        C.from_dict({"episodes": 5, "pd_episodes": 6})


def test_parse_value():
    assert C.parse_value("episodes", "40") == 40
    assert C.parse_value("actor_lr", "1e-3") == 1e-3
    assert C.parse_value("actor_hidden", "64,32") == (64, 32)
    assert C.parse_value("episode_end_update", "false") is False
    assert C.parse_value("episode_end_update", "yes") is True
    assert C.parse_value("critic_loss", "huber") == "huber"
    for name, text, fragment in [("episodes", "ten", "episodes expects int, got 'ten'"),
                                 ("episodes", "1.5", "episodes expects int"),
                                 ("actor_lr", "nan", "actor_lr expects float, got 'nan'"),
                                 ("actor_lr", "inf", "actor_lr expects float"),
                                 ("actor_hidden", "64,a", "actor_hidden expects comma-separated ints"),
                                 ("episode_end_update", "maybe", "episode_end_update expects bool")]:
        with pytest.raises(ValueError) as e:
            C.parse_value(name, text)
        assert fragment in str(e.value)
    with pytest.raises(ValueError, match="unknown config field 'epsiodes'; valid fields: episodes"):
        C.parse_value("epsiodes", "10")


# ----------------------------------------------------------------------------- policy averaging


@pytest.fixture(scope="module")
def averaged():
    """BASE with a moving average of the policy: one compiled program, the rate traced."""
    cfg = BASE.replace(policy_average=0.5)
    init, _, train = make_train(cfg)
    train_c = jax.jit(train).lower(KEY, C.hyperparams(cfg)).compile()
    return cfg, init, lambda rate: jax.block_until_ready(train_c(KEY, C.hyperparams(cfg, policy_average=rate)))


def test_policy_average_leaves_training_unchanged_and_averages_the_iterates(base, averaged, tmp_path):
    from maritime_jax.agents import learner as learner_mod
    from maritime_jax.training import checkpoint
    from maritime_jax.training.loop import deployed_policy

    cfg, init, run = averaged
    last, ref = run(1.0), base["ts"]
    # Training is the unaveraged run's, bit for bit: the average never feeds back.
    for a, b in zip(jax.tree_util.tree_leaves(last.replace(policy_avg=None)), jax.tree_util.tree_leaves(ref)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    learner = learner_mod.make(cfg)
    actor = np.asarray(learner.policy(last.agent))
    assert np.array_equal(np.asarray(learner.policy(ref.agent)), np.asarray(deployed_policy(learner, ref)))
    # Rate 1: the average is the last iterate; a rate of 1e-9 over U updates keeps the initial actor
    # (its weight (1 - 1e-9)^U); rate 0.05 lies in between, nearer the last iterates.
    np.testing.assert_allclose(np.asarray(deployed_policy(learner, last)), actor, rtol=0, atol=1e-6)
    first = np.asarray(learner.policy(init(KEY, base["hp"]).agent))
    updates = int(ref.agent.updates)
    assert updates > 100
    slow = np.asarray(run(1e-9).policy_avg)
    np.testing.assert_allclose(slow, first, rtol=0, atol=updates * 1e-9 * np.max(np.abs(actor - first)) + 1e-7)
    mid = np.asarray(run(0.05).policy_avg)
    assert np.linalg.norm(mid - actor) < np.linalg.norm(mid - first) and not np.allclose(mid, actor, atol=1e-6)
    # The averaged state is checkpointed and restored like every other leaf.
    path = str(tmp_path / "ckpt.npz")
    checkpoint.save(path, jax.device_get(last))
    shapes = jax.eval_shape(init, KEY, C.hyperparams(cfg))
    back = checkpoint.load(path, jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), shapes))
    np.testing.assert_array_equal(np.asarray(back.policy_avg), np.asarray(last.policy_avg))
