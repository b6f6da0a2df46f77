"""Named presets (``paper``, ``default``), ``--config FILE.json`` and the field documentation in ``--help``."""

import contextlib
import io
import json
import os

import pytest

from maritime_jax import cli
from maritime_jax.cli.flags import resolve_config
from maritime_jax.training import config as C
from maritime_jax.training import presets as P

# Table 1 of Alam & Carlucho (2024) and the authors' loop, written out from the spec (docs/spec/task.md),
# independently of maritime_jax: plain DDPG, TF-Agents' Huber TD loss, clean expert episodes.
PAPER_TABLE1 = {
    "actor_lr": 0.0005, "actor_lr_decay": 0.8, "critic_lr": 0.003, "critic_lr_decay": 0.7, "lr_decay_steps": 40000,
    "actor_hidden": (64, 64), "critic_obs_hidden": (32, 32), "critic_action_hidden": (16, 16),
    "critic_joint_hidden": (64, 64), "gamma": 0.95, "batch_size": 128, "buffer_size": 1000000, "max_steps": 160,
    "pd_episodes": 2000, "episodes": 5000, "noise_std": 0.15, "noise_episodes": 11000, "update_every": 10,
    "tau": 0.01, "seed": 65220, "random_episodes": 1, "episode_end_update": True, "num_envs": 1,
    "expert": "los", "kp": 4.0, "kd": 2.0, "lookahead": 2.0, "wind_speed": 0.0, "wind_dir": 0.0,
    "algo": "ddpg", "bc_weight": 0.0, "expert_noise_std": 0.0, "critic_loss": "huber", "bc_q_filter": False,
}
TINY = ["--episodes", "20", "--pd-episodes", "10", "--buffer-size", "5000", "--batch-size", "32"]


def main(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(list(argv))
        except SystemExit as e:  # --help
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def resolve(*argv):
    return resolve_config(cli.build_parser().parse_args(["train", "--out", "unused", *argv]))


def one_line_error(rc, err, *fragments):
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("maritime-jax: error: "), err
    for f in fragments:
        assert f in lines[0], lines[0]


def test_paper_preset_is_table1():
    cfg = P.preset_config("paper")
    assert {k: getattr(cfg, k) for k in PAPER_TABLE1} == PAPER_TABLE1


def test_default_preset_is_the_defaults_and_differs_from_the_paper_in_three_fields():
    assert P.preset_config("default") == C.TrainConfig()
    assert P.differs_from_preset(C.TrainConfig(), "paper") == {"bc_weight": 30.0, "expert_noise_std": 0.3,
                                                                "critic_loss": "mse"}
    assert P.differs_from_preset(P.preset_config("paper"), "paper") == {}


def test_every_field_documented_and_every_preset_key_a_field():
    assert set(C.FIELD_DOCS) == set(C.FIELDS)
    for name, (meaning, unit) in C.FIELD_DOCS.items():
        assert len(meaning) > 10 and unit, name
    for name, p in P.PRESETS.items():
        assert set(p.values) <= set(C.FIELDS), name
        assert p.description


def test_unknown_preset_in_library():
    with pytest.raises(ValueError, match="valid presets: paper, default"):
        P.preset_config("nosuch")


@pytest.mark.parametrize("command", [["train"], ["sweep"], ["bench", "train"]])
def test_help_lists_presets_and_field_docs(command):
    rc, out, _ = main(*command, "--help")
    assert rc == 0
    lines = out.splitlines()
    for name, p in P.PRESETS.items():
        assert any(line.split() == [name, *p.description.split()] for line in lines), name
    flat = lambda t: " ".join(t.split()).replace("- ", "-")  # noqa: E731  (argparse wraps at hyphens)
    text = flat(out)
    from maritime_jax.training.fields import describe

    for name, spec in C.SPECS.items():  # meaning, unit and valid values of every field, from its spec
        assert flat(describe(name, spec, C.FIELDS[name].default, C.SPECS.get(spec.of))) in text, name
    assert "--critic-loss {huber,mse}" in text and "(default mse; preset paper: huber)" in text
    assert "[rad]; valid: [0, 3.14159] (default 0.3; preset paper: 0.0)" in text  # expert_noise_std's unit, range, values
    assert "[episodes]; valid: [0, episodes] (default 2000; preset surpass: 800; preset fast: 150)" in text  # a bound: a field
    assert " V " not in text


def test_reproduce_help_lists_presets():
    rc, out, _ = main("reproduce", "--help")
    assert rc == 0
    for name, p in P.PRESETS.items():
        assert any(line.split() == [name, *p.description.split()] for line in out.splitlines()), name


def test_preset_then_flag_overrides():
    r = resolve("--preset", "paper", "--bc-weight", "5")
    assert r.preset == "paper" and r.config.bc_weight == 5.0
    assert r.config == C.TrainConfig(**{**PAPER_TABLE1, "bc_weight": 5.0})
    assert resolve().preset == "default" and resolve().config == C.TrainConfig()


def test_precedence_preset_file_flag(tmp_path):
    f = tmp_path / "c.json"
    f.write_text(json.dumps({"bc_weight": 7.0, "gamma": 0.9, "actor_hidden": [32, 32]}))
    r = resolve("--preset", "paper", "--config", str(f), "--gamma", "0.8")
    assert r.config.bc_weight == 7.0  # file over preset
    assert r.config.gamma == 0.8  # flag over file
    assert r.config.actor_hidden == (32, 32)
    assert (r.config.critic_loss, r.config.expert_noise_std) == ("huber", 0.0)  # preset where the file is silent
    assert r.preset == "paper" and r.from_file == {"bc_weight": 7.0, "gamma": 0.9, "actor_hidden": (32, 32)}
    r = resolve("--config", str(f))  # no preset: the file over the defaults
    assert (r.config.bc_weight, r.config.critic_loss, r.preset) == (7.0, "mse", "default")


def test_config_file_round_trip_takes_its_preset(tmp_path):
    cfg = P.preset_config("paper", seed=3, episodes=40, pd_episodes=16)
    f = tmp_path / "config.json"
    f.write_text(json.dumps(P.with_preset(cfg, "paper")))
    r = resolve("--config", str(f))
    assert r.config == cfg and r.preset == "paper"
    sweep_cfg = tmp_path / "sweep.json"  # a sweep's config.json: {"base": ..., "preset": ...}
    sweep_cfg.write_text(json.dumps({"base": cfg.to_dict(), "preset": "paper", "seeds": 2, "grid": {}}))
    r = resolve("--config", str(sweep_cfg), "--preset", "default")
    assert r.config == cfg and r.preset == "default"


@pytest.mark.parametrize("content, needle", [
    (None, "cannot read"),
    ("{not json", "invalid JSON"),
    ("[1, 2]", "expected a JSON object"),
    ('{"bc_weigth": 1}', "unknown config field(s) bc_weigth"),
    ('{"gamma": "high"}', "gamma expects float"),
    ('{"episodes": 2.5}', "episodes expects int"),
    ('{"actor_hidden": [64, "x"]}', "actor_hidden expects list of ints"),
    ('{"gamma": 1.5}', "gamma must be in [0, 1)"),
    ('{"preset": "nosuch"}', "unknown preset 'nosuch'; valid presets: paper, default"),
])
def test_bad_config_file_is_one_line(tmp_path, content, needle):
    f = tmp_path / "c.json"
    if content is not None:
        f.write_text(content)
    out = tmp_path / "run"
    rc, _, err = main("train", "--out", str(out), "--config", str(f))
    one_line_error(rc, err, "--config", needle)
    assert not out.exists()


@pytest.mark.parametrize("command", [["train", "--out", "D"], ["sweep", "--out", "D"], ["bench", "train"],
                                     ["reproduce", "--out", "D"]])
def test_unknown_preset_is_one_line(tmp_path, command, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = main(*command, "--preset", "nosuch")
    one_line_error(rc, err, "nosuch", "paper", "default")
    assert os.listdir(tmp_path) == []


def test_train_paper_preset_records_it(tmp_path, compile_cache):
    d = tmp_path / "D"
    rc, out, err = main("train", "--preset", "paper", "--out", str(d), "--quiet", *TINY)
    assert rc == 0, err
    assert "preset=paper" in out
    saved = json.loads((d / "config.json").read_text())
    assert (saved["bc_weight"], saved["expert_noise_std"], saved["critic_loss"], saved["preset"]) == (
        0.0, 0.0, "huber", "paper")
    summary = json.loads((d / "summary.json").read_text())
    assert summary["preset"] == "paper"
    assert summary["differs_from_preset"] == {"episodes": 20, "pd_episodes": 10, "buffer_size": 5000,
                                              "batch_size": 32}
    r = resolve("--config", str(d / "config.json"))  # a previous run's config.json as --config
    assert r.preset == "paper" and r.config == C.from_dict(saved)


def test_sweep_records_the_preset(tmp_path):
    d = tmp_path / "S"
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"episodes": 6, "pd_episodes": 3, "buffer_size": 2000, "batch_size": 32}))
    rc, out, err = main("sweep", "--preset", "paper", "--config", str(cfg), "--bc-weight", "2", "--seeds", "1",
                        "--eval-path", "none", "--devices", "1", "--out", str(d), "--quiet")
    assert rc == 0, err
    saved = json.loads((d / "config.json").read_text())
    assert saved["preset"] == "paper"
    assert (saved["base"]["episodes"], saved["base"]["critic_loss"], saved["base"]["bc_weight"]) == (6, "huber", 2.0)
    summary = json.loads((d / "summary.json").read_text())
    assert summary["preset"] == "paper"
    assert summary["base_differs_from_preset"] == {"episodes": 6, "pd_episodes": 3, "buffer_size": 2000,
                                                   "batch_size": 32, "bc_weight": 2.0}
    assert resolve("--config", str(d / "config.json")).config == C.from_dict(saved["base"])
