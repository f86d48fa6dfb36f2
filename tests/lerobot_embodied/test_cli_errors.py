"""Front-door errors: unknown types and tasks name the valid ones; malformed input exits non-zero."""

from lerobot_embodied.cli import main


def test_unknown_policy_type_names_the_available_ones(capsys):
    assert main(["train", "policy=not_a_policy", "dataset.repo_id=local/x"]) == 2
    err = capsys.readouterr().err
    assert "Unknown policy type 'not_a_policy'" in err
    assert "act" in err and "diffusion" in err and "rh_diffusion" in err


def test_unknown_env_type_names_the_available_ones(capsys):
    assert main(["eval", "env=not_an_env", "policy.path=/nowhere"]) == 2
    err = capsys.readouterr().err
    assert "Unknown env type 'not_an_env'" in err and "fetch" in err and "obstacle" in err


def test_unknown_task_names_the_valid_tasks(capsys):
    assert main(["train", "policy=act", "env=fetch", "env.task=FetchFly-v4"]) == 2
    err = capsys.readouterr().err
    assert "FetchFly-v4" in err and "FetchPush-v4" in err and "FetchReach-v4" in err


def test_record_demos_unknown_task_and_missing_env(capsys):
    assert main(["record-demos", "env=obstacle", "env.task=Nope-v0"]) == 2
    assert "Nope-v0" in capsys.readouterr().err
    assert main(["record-demos", "episodes=3"]) == 2
    assert "needs env=" in capsys.readouterr().err


def test_malformed_argument_and_unknown_command(capsys):
    assert main(["train", "steps"]) == 2
    assert "expected key=value" in capsys.readouterr().err
    assert main(["trian"]) == 2
    assert "unknown command 'trian'" in capsys.readouterr().err


def test_info_lists_plugin_types_with_distribution(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    rows = {tuple(line.split()[:3]) for line in out.splitlines()[1:]}
    assert ("env", "fetch", "lerobot_env_embodied") in rows
    assert ("env", "obstacle", "lerobot_env_embodied") in rows
    assert ("policy", "rh_diffusion", "lerobot_policy_rh_diffusion") in rows
    assert ("policy", "dagger", "lerobot_policy_dagger") in rows
    assert ("policy", "mlp", "lerobot_policy_mlp") in rows
