"""Ed25519 signatures over the exact bytes of each issued certificate file.

The signature is detached (stored beside the file and published with it), so the PDF and
the DCC XML stay byte for byte what was hashed. Anyone can verify with the laboratory's
public key (``GET /api/v1/verify/public-key``); a change of a single byte fails.

Production reads the private key from ``GAUSSLAB_SIGNING_KEY_FILE`` (make one with
``gausslab keygen``); demo and test derive a key from the secret key, which is fine for a
sandbox and worthless as a seal.
"""

from __future__ import annotations

import base64
import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from gausslab.settings import get_settings

ALGORITHM = "Ed25519"


@dataclass(frozen=True)
class SigningKey:
    private: Ed25519PrivateKey

    @property
    def public(self) -> Ed25519PublicKey:
        return self.private.public_key()

    @property
    def key_id(self) -> str:
        """The first 16 hex digits of the SHA-256 of the raw public key."""
        return key_id(self.public)

    def sign(self, data: bytes) -> str:
        """The signature of ``data``, base64."""
        return base64.b64encode(self.private.sign(data)).decode()


def key_id(public: Ed25519PublicKey) -> str:
    raw = public.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return hashlib.sha256(raw).hexdigest()[:16]


def public_key_pem(public: Ed25519PublicKey) -> str:
    return public.public_bytes(serialization.Encoding.PEM,
                               serialization.PublicFormat.SubjectPublicKeyInfo).decode()


def generate_key_pem() -> bytes:
    """A new private key, PEM (PKCS#8, unencrypted: protect the file)."""
    return Ed25519PrivateKey.generate().private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption())


@lru_cache(maxsize=1)
def signing_key() -> SigningKey:
    settings = get_settings()
    if settings.signing_key_file is not None:
        loaded = serialization.load_pem_private_key(Path(settings.signing_key_file).read_bytes(),
                                                    password=None)
        if not isinstance(loaded, Ed25519PrivateKey):
            raise ValueError(f"{settings.signing_key_file} is not an Ed25519 private key")
        return SigningKey(loaded)
    if settings.mode == "production":
        raise RuntimeError("GAUSSLAB_SIGNING_KEY_FILE must be set to issue certificates "
                           "outside demo/test (create one with `gausslab keygen`)")
    seed = HKDF(algorithm=hashes.SHA256(), length=32, salt=None,
                info=b"gausslab certificate signing").derive(settings.secret_key.encode())
    return SigningKey(Ed25519PrivateKey.from_private_bytes(seed))


def verify(data: bytes, signature: str, public: Ed25519PublicKey) -> bool:
    """True when ``signature`` (base64) is the key's signature of exactly ``data``."""
    try:
        public.verify(base64.b64decode(signature, validate=True), data)
    except (InvalidSignature, ValueError):
        return False
    return True
