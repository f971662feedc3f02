"""Certificates for zenoh's TLS transport: one private CA per deployment, one certificate per role.

``groundling security init`` makes a certificate authority and signs a key
pair for each role (``arm``, ``learner``, ``operator``) with it. Every zenoh
session of the deployment trusts that CA and nothing else, and presents its
own certificate (mutual TLS), so a peer is admitted only with a key the CA
signed; the certificate's common name is the role's name, which the access
control rules match.

The certificates are written with the ``cryptography`` package rather than by
shelling out to ``openssl``: it is a Python dependency that installs the same
everywhere (no system tool, version or configuration file to depend on), it
gives typed errors instead of parsed output, and the same library verifies the
results in the tests. Keys are EC P-256 (accepted by rustls, which zenoh uses),
written unencrypted in PKCS#8 PEM because zenoh cannot read a passphrase.
"""

from __future__ import annotations

import dataclasses
import datetime
import ipaddress
import typing
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

__all__ = ["CertificateError", "Identity", "check_files", "common_name", "issue", "load_identity", "make_ca", "verify"]

CA_DAYS = 3650  # the CA outlives the certificates it signs
CERT_DAYS = 825  # the longest validity common TLS clients still accept
BACKDATE = datetime.timedelta(minutes=5)  # tolerate clocks a little behind


class CertificateError(ValueError):
    """A certificate or key that cannot be used; the message is one line."""


@dataclasses.dataclass(frozen=True)
class Identity:
    """A certificate and its private key, both PEM."""

    name: str
    cert_pem: bytes
    key_pem: bytes

    @property
    def certificate(self) -> x509.Certificate:
        return x509.load_pem_x509_certificate(self.cert_pem)

    def private_key(self) -> ec.EllipticCurvePrivateKey:
        key = serialization.load_pem_private_key(self.key_pem, password=None)
        if not isinstance(key, ec.EllipticCurvePrivateKey):
            raise CertificateError(f"{self.name}: expected an EC private key")
        return key


def _new_key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())


def _subject(name: str, organisation: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, organisation), x509.NameAttribute(NameOID.COMMON_NAME, name)])


def _san(hosts: typing.Iterable[str]) -> x509.SubjectAlternativeName:
    names: list[x509.GeneralName] = []
    for host in dict.fromkeys(hosts):  # unique, in order
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host.strip("[]"))))
        except ValueError:
            names.append(x509.DNSName(host))
    return x509.SubjectAlternativeName(names)


def make_ca(name: str = "groundling CA", organisation: str = "groundling", days: int = CA_DAYS) -> Identity:
    """A new self-signed CA that may sign end-entity certificates only (path length 0)."""
    key = _new_key()
    subject = _subject(name, organisation)
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return Identity(name, cert.public_bytes(serialization.Encoding.PEM), _key_pem(key))


def issue(ca: Identity, name: str, hosts: typing.Sequence[str], days: int = CERT_DAYS) -> Identity:
    """A certificate for ``name`` (its common name) valid as TLS server and client for ``hosts``.

    Every zenoh peer both listens and connects, so each certificate carries
    both extended key usages; ``hosts`` (DNS names or IP addresses) become the
    subject alternative names a connecting peer checks.
    """
    if not hosts:
        raise CertificateError(f"{name}: a certificate needs at least one host name or address")
    ca_cert, ca_key = ca.certificate, ca.private_key()
    key = _new_key()
    now = datetime.datetime.now(datetime.UTC)
    organisation = ca_cert.subject.get_attributes_for_oid(NameOID.ORGANIZATION_NAME)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_subject(name, str(organisation[0].value) if organisation else "groundling"))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - BACKDATE)
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        .add_extension(_san(hosts), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return Identity(name, cert.public_bytes(serialization.Encoding.PEM), _key_pem(key))


def load_identity(name: str, cert_pem: bytes, key_pem: bytes) -> Identity:
    """An identity read back from files, checked: the key is the certificate's."""
    try:
        identity = Identity(name, cert_pem, key_pem)
        cert, key = identity.certificate, identity.private_key()
    except (ValueError, TypeError):
        raise CertificateError(f"{name}: not a PEM certificate and EC private key") from None
    if _spki(cert.public_key()) != _spki(key.public_key()):
        raise CertificateError(f"{name}: the private key does not belong to the certificate")
    return identity


def common_name(cert: x509.Certificate) -> str:
    """The certificate's common name ('' if it has none)."""
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else ""


def verify(ca_pem: bytes, cert_pem: bytes, *, at: datetime.datetime | None = None) -> x509.Certificate:
    """Check that ``cert_pem`` was signed by the CA in ``ca_pem`` and is valid now; returns it."""
    try:
        ca = x509.load_pem_x509_certificate(ca_pem)
        cert = x509.load_pem_x509_certificate(cert_pem)
    except ValueError as exc:
        raise CertificateError(f"not a PEM certificate ({exc})") from None
    try:
        cert.verify_directly_issued_by(ca)
    except (InvalidSignature, ValueError, TypeError) as exc:
        raise CertificateError(f"{common_name(cert)!r} is not signed by CA {common_name(ca)!r} ({exc or 'bad signature'})") from None
    now = at or datetime.datetime.now(datetime.UTC)
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise CertificateError(f"{common_name(cert)!r} is valid from {cert.not_valid_before_utc:%Y-%m-%d} to {cert.not_valid_after_utc:%Y-%m-%d}, not now")
    return cert


def _read(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise CertificateError(f"{path}: cannot read: {exc.strerror}") from None


def check_files(ca_path: str, cert_path: str, key_path: str) -> None:
    """Check the files a TLS config names: a CA certificate, our certificate signed by it, and its key.

    So a wrong or damaged file is a one-line error naming it when the config
    loads, not a TLS failure deep in zenoh when the bus opens.
    """
    ca_pem, cert_pem = _read(ca_path), _read(cert_path)
    try:
        x509.load_pem_x509_certificate(ca_pem)
    except ValueError:
        raise CertificateError(f"{ca_path}: not a PEM certificate") from None
    try:
        verify(ca_pem, cert_pem)
    except CertificateError as exc:
        raise CertificateError(f"{cert_path}: {exc}") from None
    try:
        key = serialization.load_pem_private_key(_read(key_path), password=None)
    except (ValueError, TypeError):
        raise CertificateError(f"{key_path}: not an unencrypted PEM private key") from None
    if _spki(key.public_key()) != _spki(x509.load_pem_x509_certificate(cert_pem).public_key()):
        raise CertificateError(f"{key_path}: not the private key of {cert_path}")


def _spki(public_key: typing.Any) -> bytes:
    return public_key.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)
