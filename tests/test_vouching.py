"""The supervisor's one-time tokens (jde_runtime/security/vouching.py), the runtime's reading
of them and the ownership rule they feed (jde_runtime/security/identity.py); the attacks on a
real stack are in tests/test_security_ownership.py."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from jde_runtime.security.identity import Owner, Owners
from jde_runtime.security.vouching import (
    VOUCHER_FILE_ENV,
    VOUCHES_ENV,
    Vouchers,
    VouchRegistry,
    take_voucher,
)


@pytest.fixture
def vouchers():
    made = Vouchers(["vff", "navigation"], reader="runtime")
    yield made
    made.close()


def taken(env: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> str:
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    return take_voucher()


def test_a_launch_gets_a_private_file_never_the_token_in_its_environment(vouchers, monkeypatch):
    env = vouchers.launch("vff")
    path = Path(env[VOUCHER_FILE_ENV])
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(vouchers.directory.stat().st_mode) == 0o700
    token = path.read_text()
    assert token not in "".join(env.values())
    assert taken(env, monkeypatch) == token
    assert not path.exists() and VOUCHER_FILE_ENV not in os.environ  # read once, then gone
    assert taken(env, monkeypatch) == ""  # a second reader of the same path gets nothing
    assert vouchers.launch("give-way") == {}  # a name the supervisor does not vouch for
    assert vouchers.launch("runtime") == {VOUCHES_ENV: str(vouchers.directory)}


def test_a_token_vouches_once_for_its_launch_only(vouchers, monkeypatch):
    registry = VouchRegistry(str(vouchers.directory))
    assert registry.manages("vff") and not registry.manages("give-way")
    first = taken(vouchers.launch("vff"), monkeypatch)
    assert registry.vouches("vff", first, "a")
    assert registry.vouches("vff", first, "a")  # the same process, every describe round
    assert not registry.vouches("vff", first, "thief")  # a copy, presented by another one
    assert not registry.vouches("navigation", first, "a")  # another name's
    assert not registry.ended("vff", first)
    vouchers.ended("vff")
    assert registry.ended("vff", first)  # its process is gone: its owner is released
    second = taken(vouchers.launch("vff"), monkeypatch)
    assert registry.vouches("vff", second, "b")
    assert not registry.vouches("vff", first, "a")  # the dead launch's vouches no more
    assert not VouchRegistry(None).vouches("vff", second, "b")  # no supervisor: nobody


def owner(instance: str, vouched: bool, started: float = 10.0) -> Owner:
    return Owner(name="vff", zid=instance, instance=instance, started=started, vouched=vouched)


def test_a_name_the_supervisor_launches_is_owned_by_a_vouched_process_or_nobody():
    owners = Owners()
    impostor, restart = owner("impostor", False, started=1.0), owner("restart", True)
    claim = owners.claim("vff", [impostor], vouched_only=True)
    assert claim.owner is None and claim.impostors == [impostor]
    claim = owners.claim("vff", [impostor, restart], vouched_only=True)
    assert claim.owner == restart and claim.new and claim.impostors == [impostor]
    # Without a supervisor (processes started by hand) the first still wins.
    hand = Owners()
    assert hand.claim("vff", [impostor]).owner == impostor
