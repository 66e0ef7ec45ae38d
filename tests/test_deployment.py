"""Deployment files and the host faults of a fault plan: clear errors before anything runs."""

from pathlib import Path

import pytest
from cryptography.hazmat.primitives import serialization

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


def _deploy_file(tmp_path, hosts: int) -> Path:
    text = THREE_HOSTS.read_text()
    f = tmp_path / "lab.toml"
    f.write_text(
        text if hosts == 3 else text + '\n[[hosts]]\nname = "swarm-d"\nrobots = "9-"\nconnect = ["tls/10.0.0.1:7447"]\n'
    )
    return f


def _cli(capsys, *argv) -> tuple[int, str]:
    from forage.cli import main

    code = main(["certs", *argv])
    out = capsys.readouterr()
    return code, out.out + out.err


def test_certs_keep_their_ca_and_its_key_and_sign_a_new_host_with_it(tmp_path, capsys):
    from cryptography import x509

    f = _deploy_file(tmp_path, 3)
    assert _cli(capsys, "--deploy", str(f))[0] == 0
    certs = tmp_path / "certs"
    ca = (certs / "ca.pem").read_bytes()
    assert (certs / "ca.key").stat().st_mode & 0o777 == 0o600
    stamp = {p.name: p.read_bytes() for p in certs.iterdir()}
    code, said = _cli(capsys, "--deploy", str(f))  # again: nothing replaced, and it says so
    assert code == 0 and f"nothing to write: every host's files are in {certs} (10 kept)" in said
    assert {p.name: p.read_bytes() for p in certs.iterdir()} == stamp
    f = _deploy_file(tmp_path, 4)  # a host added: only its files are new, signed by the kept CA
    code, said = _cli(capsys, "--deploy", str(f))
    assert code == 0 and "new: swarm-d" in said and (certs / "ca.pem").read_bytes() == ca
    issued = x509.load_pem_x509_certificate((certs / "swarm-d.pem").read_bytes())
    issued.verify_directly_issued_by(x509.load_pem_x509_certificate(ca))
    assert all((certs / n).read_bytes() == b for n, b in stamp.items() if n != "routers.txt")


def test_certs_never_replace_a_ca_without_force(tmp_path, capsys):
    f = _deploy_file(tmp_path, 3)
    assert _cli(capsys, "--deploy", str(f))[0] == 0
    certs = tmp_path / "certs"
    own = tmp_path / "own"
    own.mkdir()
    (own / "ca.pem").write_bytes((certs / "ca.pem").read_bytes())
    (own / "ca.key").write_bytes((certs / "ca.key").read_bytes())
    (certs / "ca.key").unlink()  # a CA whose key is not here
    code, said = _cli(capsys, "--deploy", str(f))
    assert code == 2 and "its key is not there" in said and "--force" in said
    assert _cli(capsys, "--deploy", str(f), "--ca-cert", str(own / "ca.pem"), "--ca-key", str(own / "ca.key"))[0] == 0
    code, said = _cli(capsys, "--deploy", str(f), "--force")  # a new CA, every host's files anew
    assert code == 0 and "0 kept" in said
    code, said = _cli(capsys, "--deploy", str(f), "--ca-cert", str(own / "ca.pem"), "--ca-key", str(own / "ca.key"))
    assert code == 2 and "another CA is there" in said


def test_certs_refuse_a_ca_key_that_is_not_the_certificate_s(tmp_path, capsys):
    from deploy.certs import _pem_key, new_ca

    f = _deploy_file(tmp_path, 3)
    own = tmp_path / "own"
    own.mkdir()
    _, cert = new_ca()
    other_key, _ = new_ca()
    (own / "ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    (own / "other.key").write_bytes(_pem_key(other_key))
    code, said = _cli(capsys, "--deploy", str(f), "--ca-cert", str(own / "ca.pem"), "--ca-key", str(own / "other.key"))
    assert code == 2 and said.count("\n") == 1
    assert f"--ca-key {own / 'other.key'}: not the key of the certificate {own / 'ca.pem'}" in said
    assert not (tmp_path / "certs").exists()


def test_a_new_ca_for_a_smaller_deployment_leaves_no_dropped_host_s_files(tmp_path, capsys):
    assert _cli(capsys, "--deploy", str(_deploy_file(tmp_path, 4)))[0] == 0
    certs = tmp_path / "certs"
    assert (certs / "swarm-d.pem").exists()
    code, said = _cli(capsys, "--deploy", str(_deploy_file(tmp_path, 3)), "--force")
    assert code == 0 and "removed, of hosts no longer in the file: swarm-d" in said
    assert not list(certs.glob("swarm-d.*"))
