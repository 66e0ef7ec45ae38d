"""Deployment files and the host faults of a fault plan: clear errors before anything runs."""

from pathlib import Path

import pytest

from deploy.deployment import DeploymentError, load_deployment
from protocol.scenario import Scenario

THREE_HOSTS = Path(__file__).parent.parent / "deploy" / "three_hosts.toml"


def faults(**values) -> Scenario:
    return Scenario(robots=8).with_overrides(**{f"faults.{k}": v for k, v in values.items()})


def test_bad_deployment_files_are_clear_errors(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text('[[hosts]]\nname = "a"\nruns = ["world", "robots"]\nlisten = ["tcp/x:1"]\n')
    with pytest.raises(DeploymentError, match="server"):
        load_deployment(f)
    f.write_text('[[hosts]]\nname = "a"\nruns = ["world", "cooks"]\n')
    with pytest.raises(DeploymentError, match="a.runs"):
        load_deployment(f)


@pytest.mark.parametrize(
    "plan, error",
    [
        ({"host_down": "swarm-c", "host_down_at_s": 10.0}, "no host 'swarm-c'"),
        ({"host_down": "arena", "host_down_at_s": 10.0}, "runs the world"),
        ({"partition_s": 30.0}, "name one in faults.partition_host"),  # two robots' hosts
        ({"partition_s": 30.0, "partition_host": "nowhere"}, "no host 'nowhere'"),
    ],
)
def test_host_faults_must_name_a_host_the_run_can_lose(plan, error):
    with pytest.raises(DeploymentError, match=error):
        load_deployment(THREE_HOSTS).check_faults(faults(**plan))


def test_a_partition_cuts_the_named_host_or_the_one_robots_host(tmp_path):
    three = load_deployment(THREE_HOSTS)
    assert three.partitioned_host(faults(partition_s=30.0, partition_host="swarm-b")) == "swarm-b"
    assert three.partitioned_host(faults()) is None
    two = tmp_path / "two.toml"
    two.write_text(
        '[[hosts]]\nname = "w"\nruns = ["world", "server"]\nlisten = ["tls/10.0.0.1:7447"]\n'
        '[[hosts]]\nname = "r"\nrobots = "0-"\nconnect = ["tls/10.0.0.1:7447"]\n'
    )
    assert load_deployment(two).partitioned_host(faults(partition_s=30.0)) == "r"


@pytest.mark.parametrize(
    "extra, says",
    [
        ("[run]\nbogus = 1\n", "run.bogus: unknown key (known: certs, clock, faults"),
        ("[run]\nspeed = 0\n", "run.speed: expected a number above 0, got 0"),
        ('[run]\ninsecure = "yes"\n', "run.insecure: expected true or false, got 'yes'"),
        ("[run]\nspeed = 2\n[colour]\n", "colour: unknown key (known: hosts, run)"),
        ('[[hosts]]\nname = "b"\nrobot = "0-"\n', "hosts[1].robot: unknown key"),
    ],
)
def test_a_deployment_file_with_a_typo_is_one_line_naming_the_file_and_the_key(tmp_path, extra, says):
    f = tmp_path / "d.toml"
    f.write_text('[[hosts]]\nname = "a"\nruns = ["world", "server", "robots"]\nlisten = ["tcp/x:1"]\n' + extra)
    with pytest.raises(DeploymentError) as err:
        load_deployment(f)
    assert str(err.value).startswith(f"deployment file {f}: ") and says in str(err.value), err.value


@pytest.mark.parametrize(
    "text, says",
    [
        ("[faults]\nuploads_los = 0.2\n", "faults.uploads_los: unknown parameter"),
        ("[faults]\nuploads_loss = 2\n", "faults.uploads_loss: 2.0 is outside [0, 1]"),
        ("[faults]\nuploads_loss = 0.2\n[fault]\ncrash_robots = 1\n", "fault: unknown key"),
        ("[fault]\ncrash_robots = 1\n", "expected a [faults] table"),
    ],
)
def test_a_fault_plan_with_a_typo_is_one_line_naming_the_file(tmp_path, text, says):
    from protocol.scenario import ScenarioError, load_fault_plan

    f = tmp_path / "plan.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_fault_plan(f, Scenario())
    assert str(err.value).startswith(f"fault plan {f}: ") and says in str(err.value), err.value
