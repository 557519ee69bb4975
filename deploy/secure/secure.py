"""The goanav secure profile: test certificates, credentials, Zenoh configs, a router.

    python deploy/secure/secure.py certs [--out DIR] [--identity NAME ...] [--force]
    python deploy/secure/secure.py acl                  # print the router's access control
    python deploy/secure/secure.py router [--listen tls/127.0.0.1:7448]

``certs`` (what ``make certs`` runs) makes, with openssl, in DIR (default
deploy/secure/certs, git-ignored):

* ``ca.key``, ``ca.crt``: a test certificate authority (EC P-256);
* ``router.key``, ``router.crt`` and, per identity of the policy (deploy/secure/acl.yaml)
  and each ``--identity``, ``NAME.key``, ``NAME.crt`` (common name NAME, SAN DNS:localhost,
  IP:127.0.0.1, server and client use) and ``NAME.password`` (random);
* ``users.txt``: the router's user/password dictionary (``NAME:password`` lines);
* ``router.json5`` and ``client-NAME.json5``: complete Zenoh configs (absolute paths),
  for tools outside goanav (zenohd, zenoh-c, a real sensor's driver).

Existing keys, certificates and passwords are kept (so adding an identity does not
invalidate the others) unless ``--force``. Secret files are written with mode 0600.
goanav services do not read the JSON5 files: ``shared.zconfig`` builds the same config
from ``zenoh.profile: secure`` and ``zenoh.identity``.
"""
from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from shared.zconfig import (SECURE_DIR, SECURE_POLICY, SECURE_ROUTER, ZenohSettings,
                            acl_config, build_config, config_dict, load_policy)

ROUTER = "router"
CA_CN = "goanav-test-ca"
LEAF_EXT = ("basicConstraints=critical,CA:FALSE\n"
            "keyUsage=critical,digitalSignature\n"
            "extendedKeyUsage=serverAuth,clientAuth\n"
            "subjectAltName=DNS:localhost,IP:127.0.0.1\n")


class CertError(RuntimeError):
    pass


def openssl_available() -> bool:
    return shutil.which("openssl") is not None


def _openssl(*args: str) -> None:
    try:
        subprocess.run(["openssl", *args], check=True, capture_output=True, text=True)
    except FileNotFoundError:
        raise CertError("openssl not found: install it (apt-get install openssl)") from None
    except subprocess.CalledProcessError as exc:
        raise CertError(f"openssl {' '.join(args[:2])} failed: {exc.stderr.strip()}") from None


def _write_secret(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(path, 0o600)


def _key(path: Path) -> None:
    _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256",
             "-out", str(path))
    os.chmod(path, 0o600)


def make_ca(out: Path, days: int) -> None:
    _key(out / "ca.key")
    _openssl("req", "-x509", "-new", "-key", str(out / "ca.key"), "-sha256", "-days", str(days),
             "-subj", f"/CN={CA_CN}", "-addext", "basicConstraints=critical,CA:TRUE",
             "-addext", "keyUsage=critical,keyCertSign,cRLSign", "-out", str(out / "ca.crt"))


def make_leaf(out: Path, name: str, days: int) -> None:
    """``name.key`` and ``name.crt`` (CN=name) signed by the CA in ``out``."""
    _key(out / f"{name}.key")
    with tempfile.TemporaryDirectory() as tmp:
        csr, ext = Path(tmp) / "req.csr", Path(tmp) / "ext.cnf"
        ext.write_text(LEAF_EXT)
        _openssl("req", "-new", "-key", str(out / f"{name}.key"), "-subj", f"/CN={name}",
                 "-out", str(csr))
        _openssl("x509", "-req", "-in", str(csr), "-CA", str(out / "ca.crt"), "-CAkey",
                 str(out / "ca.key"), "-set_serial", f"0x{secrets.token_hex(8)}", "-days",
                 str(days), "-sha256", "-extfile", str(ext), "-out", str(out / f"{name}.crt"))


def check_name(name: str) -> str:
    if not name or any(c in name for c in ":/\\ \t\n") or name.startswith("."):
        raise CertError(f"identity {name!r}: use letters, digits, '-', '_' ('router' is the router)")
    return name


def make_certs(out: str | Path = SECURE_DIR, identities: list[str] | None = None,
               policy_file: str | Path = SECURE_POLICY, days: int = 90,
               force: bool = False) -> list[str]:
    """Everything the secure profile needs in ``out``; returns the identities made or kept."""
    out = Path(out)
    policy = load_policy(policy_file)
    acl_config(policy)  # refuse a bad policy before making anything
    names = [check_name(n) for n in dict.fromkeys([*policy["identities"], *(identities or [])])]
    if ROUTER in names:
        raise CertError("'router' is the router's certificate, not a client identity")
    out.mkdir(parents=True, exist_ok=True)
    os.chmod(out, 0o700)
    if force or not (out / "ca.crt").is_file() or not (out / "ca.key").is_file():
        force = True  # a new CA invalidates every certificate
        make_ca(out, days)
    for name in [ROUTER, *names]:
        if force or not (out / f"{name}.crt").is_file() or not (out / f"{name}.key").is_file():
            make_leaf(out, name, days)
    lines = []
    for name in names:
        pw_file = out / f"{name}.password"
        if force or not pw_file.is_file() or not pw_file.read_text().strip():
            _write_secret(pw_file, secrets.token_urlsafe(24) + "\n")
        lines.append(f"{name}:{pw_file.read_text().strip()}")
    _write_secret(out / "users.txt", "\n".join(lines) + "\n")
    write_configs(out, names, policy_file)
    return names


def write_configs(out: Path, names: list[str], policy_file: str | Path = SECURE_POLICY) -> None:
    """``router.json5`` and ``client-NAME.json5``, from the same code as the services use."""
    router = ZenohSettings(mode="router", profile="secure", secure_dir=str(out.resolve()),
                           acl_file=str(Path(policy_file).resolve()))
    _write_secret(out / "router.json5", json.dumps(config_dict(router), indent=2) + "\n")
    for name in names:
        client = ZenohSettings(profile="secure", identity=name, secure_dir=str(out.resolve()))
        _write_secret(out / f"client-{name}.json5", json.dumps(config_dict(client), indent=2) + "\n")


# ------------------------------------------------------------------------- commands
def _certs(args: argparse.Namespace) -> int:
    try:
        names = make_certs(args.out, args.identity, args.policy, args.days, args.force)
    except (CertError, ValueError) as exc:
        print(f"secure certs: {exc}", file=sys.stderr)
        return 1
    print(f"secure profile files in {args.out}: CA, router, identities {', '.join(names)}")
    return 0


def _acl(args: argparse.Namespace) -> int:
    print(json.dumps(acl_config(load_policy(args.policy)), indent=2))
    return 0


def _router(args: argparse.Namespace) -> int:
    import zenoh

    from shared.node import install_stop_signals

    s = ZenohSettings(mode="router", profile="secure", listen=[args.listen],
                      secure_dir=args.dir, acl_file=args.policy)
    stop = threading.Event()
    install_stop_signals(stop)
    with zenoh.open(build_config(s)):
        print(f"secure router listening on {args.listen}", flush=True)
        while not stop.wait(0.5):
            pass
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="deploy/secure/secure.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("certs", help="make the test CA, certificates, passwords and configs")
    c.add_argument("--out", default=str(SECURE_DIR), help=f"folder (default {SECURE_DIR})")
    c.add_argument("--identity", action="append", default=[], metavar="NAME",
                   help="an extra identity beyond the policy's (repeatable)")
    c.add_argument("--policy", default=str(SECURE_POLICY), help="access-control policy (YAML)")
    c.add_argument("--days", type=int, default=90, help="certificate validity, days")
    c.add_argument("--force", action="store_true", help="make everything anew (new CA)")
    c.set_defaults(func=_certs)
    a = sub.add_parser("acl", help="print the router's Zenoh access_control section as JSON")
    a.add_argument("--policy", default=str(SECURE_POLICY), help="access-control policy (YAML)")
    a.set_defaults(func=_acl)
    r = sub.add_parser("router", help="run a secure Zenoh router (Ctrl-C stops it)")
    r.add_argument("--listen", default=SECURE_ROUTER, help=f"TLS endpoint (default {SECURE_ROUTER})")
    r.add_argument("--dir", default=None, help=f"certificate folder (default {SECURE_DIR})")
    r.add_argument("--policy", default=None, help=f"access-control policy (default {SECURE_POLICY})")
    r.set_defaults(func=_router)
    args = p.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
