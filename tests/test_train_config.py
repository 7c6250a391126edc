from pathlib import Path

import pytest

CONF = Path(__file__).resolve().parent.parent / "conf"


@pytest.fixture()
def compose_train(compose_config):
    """``conf/train.yaml`` with the ``hydra`` node (the run and sweep settings)."""
    return lambda overrides=(): compose_config(overrides, return_hydra_config=True)


def test_train_config_composes_with_every_data_and_split_choice(compose_train):
    data = sorted(p.stem for p in (CONF / "data").glob("*.yaml"))
    splits = sorted(p.stem for p in (CONF / "split").glob("*.yaml"))
    assert {"synthetic_tiny", "synthetic_paper", "folder"} <= set(data)
    assert {"known", "known_blocked", "location", "gesture", "user", "object"} <= set(splits)
    for d in data:
        for s in splits:
            over = [f"data={d}", f"split={s}"] + (["data.path=/some/dir"] if d == "folder" else [])
            cfg = compose_train(over)
            assert cfg.hydra.job.chdir is False
            assert cfg.split.kind == s
            assert cfg.seed == 0


def test_seed_override_reaches_split(compose_train):
    cfg = compose_train(["seed=7"])
    assert cfg.split.seed == 7


def test_every_experiment_composes(compose_train):
    names = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
    assert {"compare", "paper_table4", "guess_ratio", "demo_length"} <= set(names)
    for name in names:
        cfg = compose_train([f"experiment={name}"])
        assert cfg.hydra.mode.name == "MULTIRUN"
        assert cfg.hydra.sweeper.params, name
    assert compose_train(["experiment=guess_ratio"]).task == "guess_ratio"
    assert compose_train(["experiment=compare"]).data.path.endswith("synthetic_paper")


def test_model_trainer_logger_groups_compose(compose_train):
    for model in ("svm", "random_forest", "mlp", "ensemble", "cnn", "gru", "tcn"):
        assert compose_train([f"model={model}"]).model.name == model
    assert compose_train(["trainer=ddp"]).trainer.strategy == "ddp"
    assert compose_train(["logger=none"]).logger.enabled is False
