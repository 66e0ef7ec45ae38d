"""``forage certs``: the deployment's certificate authority and one certificate per host.

Each host's certificate carries its names and addresses as subject alternative
names (routers verify the name they connect to) and ``host-<name>`` as its common
name, by which the world's router knows which robots that host may speak for. Each
host's router also logs in to the world's with a password of its own
(``<host>.login``); the world's host checks them against ``routers.txt``. A user's
own CA (``--ca-cert``/``--ca-key``) may sign instead of a new one.

What each host needs: ``ca.pem``, ``<host>.pem``, ``<host>.key`` and ``<host>.login``;
the world's host also ``routers.txt``. Keys and logins are written 0600.
"""

from __future__ import annotations

import datetime
import ipaddress
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from deploy.deployment import Deployment, DeploymentError, Host
from protocol.security import Credentials, host_common_name, new_credentials, read_credentials, write_private

VALID_DAYS = 365
CA_NAME = "swarm-forage deployment CA"


@dataclass(frozen=True)
class HostFiles:
    """Where one host's TLS material and router login are."""

    ca: Path
    cert: Path
    key: Path
    login: Path
    routers: Path  # the world's host: every other router's login

    def tls(self, listen: bool) -> dict:
        """The ``transport/link/tls`` section of this host's router: mutual TLS, names
        verified; certificates presented both when listening and when connecting."""
        section = {
            "root_ca_certificate": str(self.ca),
            "enable_mtls": True,
            "verify_name_on_connect": True,
            "connect_private_key": str(self.key),
            "connect_certificate": str(self.cert),
        }
        if listen:
            section.update(listen_private_key=str(self.key), listen_certificate=str(self.cert))
        return section

    def router_login(self) -> Credentials:
        return read_credentials(self.login)


@dataclass(frozen=True)
class Issued:
    """What ``make_certs`` did in the deployment's certificate folder."""

    written: list[Path]
    kept: list[Path]
    removed: list[Path]  # a dropped host's files, under a new CA


def host_files(deployment: Deployment, host: Host) -> HostFiles:
    d = deployment.certs
    return HostFiles(
        d / "ca.pem", d / f"{host.name}.pem", d / f"{host.name}.key", d / f"{host.name}.login", d / "routers.txt"
    )


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _pem_key(key) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _san(names: list[str]) -> x509.SubjectAlternativeName:
    out: list[x509.GeneralName] = []
    for n in names:
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(n)))
        except ValueError:
            out.append(x509.DNSName(n))
    return x509.SubjectAlternativeName(out)


def _builder(subject: x509.Name, issuer: x509.Name, public_key, days: int) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
    )


def new_ca(days: int = VALID_DAYS):
    key = ec.generate_private_key(ec.SECP256R1())
    usage = x509.KeyUsage(True, False, False, False, False, True, True, False, False)
    cert = (
        _builder(_name(CA_NAME), _name(CA_NAME), key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(usage, critical=True)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def host_certificate(ca_key, ca_cert, common_name: str, names: list[str], days: int = VALID_DAYS):
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        _builder(_name(common_name), ca_cert.subject, key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_san(names), critical=False)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), False)
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def load_ca(cert_file: str, key_file: str):
    """A CA's certificate and unencrypted key from PEM files; any file that is not one is
    a DeploymentError naming it."""
    try:
        cert = x509.load_pem_x509_certificate(Path(cert_file).read_bytes())
    except (OSError, ValueError) as exc:
        raise DeploymentError(f"--ca-cert {cert_file}: not a PEM certificate ({_why(exc)})") from None
    try:
        key = serialization.load_pem_private_key(Path(key_file).read_bytes(), password=None)
    except (OSError, ValueError, TypeError) as exc:
        raise DeploymentError(f"--ca-key {key_file}: not an unencrypted PEM private key ({_why(exc)})") from None
    if _public(key.public_key()) != _public(cert.public_key()):
        # certificates signed with it would name this CA as issuer and fail every check
        raise DeploymentError(
            f"--ca-key {key_file}: not the key of the certificate {cert_file} (their public keys differ)"
        )
    return cert, key


def _public(public_key) -> bytes:
    return public_key.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)


def _why(exc: Exception) -> str:
    return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).split(".")[0][:120]


def make_certs(
    deployment: Deployment, ca_cert_file: str | None = None, ca_key_file: str | None = None, force: bool = False
) -> Issued:
    """The CA, each host's key and certificate, each router's login and the world's list
    of them: which files were written, which kept, and which removed.

    A CA this command made keeps its key beside it (``ca.key``, 0600): run again, it signs
    for hosts new to the deployment file and keeps every host's files that are there, so
    that adding a host reissues nothing. A CA is never replaced without ``force``; a CA
    whose key is not here signs only through ``--ca-cert``/``--ca-key``.
    """
    d = deployment.certs
    ca_cert, ca_key, fresh = _the_ca(d, ca_cert_file, ca_key_file, force)
    d.mkdir(parents=True, exist_ok=True)
    written, kept = [], []
    if fresh:
        (d / "ca.pem").write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
        written.append(d / "ca.pem")
        if not ca_cert_file:
            write_private(d / "ca.key", _pem_key(ca_key).decode())
            written.append(d / "ca.key")
    logins = {}
    for host in deployment.hosts:
        files = host_files(deployment, host)
        cn = host_common_name(host.name)
        if not fresh and all(p.exists() for p in (files.cert, files.key, files.login)):
            logins[cn] = read_credentials(files.login)
            kept += [files.cert, files.key, files.login]
            continue
        logins[cn] = new_credentials([cn])[cn]
        key, cert = host_certificate(ca_key, ca_cert, cn, host.address_names() + [host.name])
        write_private(files.key, _pem_key(key).decode())
        files.cert.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        write_private(files.login, logins[cn].line() + "\n")
        written += [files.cert, files.key, files.login]
    routers = host_files(deployment, deployment.hub).routers
    others = [logins[host_common_name(h.name)] for h in deployment.hosts if h is not deployment.hub]
    text = "".join(c.line() + "\n" for c in others)
    if not routers.exists() or routers.read_text() != text:
        write_private(routers, text)
        written.append(routers)
    else:
        kept.append(routers)
    return Issued(written, kept, _drop_stale(deployment) if fresh else [])


def _drop_stale(deployment: Deployment) -> list[Path]:
    """Under a new CA, the files of hosts no longer in the deployment are gone: signed by
    the old CA, they would only mislead whoever copies the folder."""
    ours = {deployment.certs / f"{h.name}{ext}" for h in deployment.hosts for ext in (".pem", ".key", ".login")}
    gone = []
    for p in sorted(deployment.certs.iterdir()):
        if p.suffix in (".pem", ".key", ".login") and p.stem != "ca" and p not in ours:
            p.unlink()
            gone.append(p)
    return gone


def _the_ca(d: Path, ca_cert_file: str | None, ca_key_file: str | None, force: bool):
    """(certificate, key, whether it is new here): the user's, the kept one, or a new one."""
    here = d / "ca.pem"
    if ca_cert_file:
        cert, key = load_ca(ca_cert_file, ca_key_file)
        same = here.exists() and here.read_bytes() == cert.public_bytes(serialization.Encoding.PEM)
        if here.exists() and not same and not force:
            raise DeploymentError(f"{here}: another CA is there; --force replaces it and reissues every host's files")
        return cert, key, not same
    if here.exists() and not force:
        if not (d / "ca.key").exists():
            raise DeploymentError(
                f"{here}: its key is not there (your own CA?): sign with --ca-cert/--ca-key, or --force for a new CA"
            )
        cert, key = load_ca(str(here), str(d / "ca.key"))
        return cert, key, False
    key, cert = new_ca()
    return cert, key, True
