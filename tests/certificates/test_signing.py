"""Ed25519 signatures of certificate files: they verify, a one-byte change fails, and
production refuses to sign without a key of its own."""

import subprocess
import sys

import pytest
from cryptography.hazmat.primitives import serialization

from gausslab.certificates import signing
from gausslab.settings import Settings

PDF = b"%PDF-1.4\n% a certificate\n" + bytes(range(256)) * 8


def test_a_signature_verifies_and_fails_after_any_one_byte_change():
    key = signing.signing_key()
    signature = key.sign(PDF)
    assert signing.verify(PDF, signature, key.public)
    for position in (0, len(PDF) // 2, len(PDF) - 1):
        changed = bytearray(PDF)
        changed[position] ^= 0x01
        assert not signing.verify(bytes(changed), signature, key.public), position
    assert not signing.verify(PDF + b"\n", signature, key.public)
    assert not signing.verify(PDF, "not base64!", key.public)


def test_the_key_id_names_the_public_key():
    key = signing.signing_key()
    other = signing.SigningKey(serialization.load_pem_private_key(signing.generate_key_pem(),
                                                                  password=None))
    assert len(key.key_id) == 16 and key.key_id != other.key_id
    assert not signing.verify(PDF, other.sign(PDF), key.public)
    assert "BEGIN PUBLIC KEY" in signing.public_key_pem(key.public)


def test_production_signs_only_with_its_own_key(tmp_path, monkeypatch):
    monkeypatch.setattr(signing, "get_settings",
                        lambda: Settings(mode="production", secret_key="x" * 40))
    signing.signing_key.cache_clear()
    try:
        with pytest.raises(RuntimeError, match="GAUSSLAB_SIGNING_KEY_FILE"):
            signing.signing_key()
        out = tmp_path / "signing.pem"
        done = subprocess.run([sys.executable, "-m", "gausslab.cli", "keygen", "--out", str(out)],
                              capture_output=True, text=True, check=False)
        assert done.returncode == 0, done.stderr
        assert out.stat().st_mode & 0o777 == 0o600
        again = subprocess.run([sys.executable, "-m", "gausslab.cli", "keygen", "--out",
                                str(out)], capture_output=True, text=True, check=False)
        assert again.returncode != 0  # never overwrites a key
        monkeypatch.setattr(signing, "get_settings", lambda: Settings(
            mode="production", secret_key="x" * 40, signing_key_file=out))
        signing.signing_key.cache_clear()
        key = signing.signing_key()
        assert signing.verify(PDF, key.sign(PDF), key.public)
    finally:
        signing.signing_key.cache_clear()
