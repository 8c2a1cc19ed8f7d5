"""The exposure check of every program: a session that listens or connects beyond loopback
without authentication is refused unless the user says ``--insecure`` (env ``JDE_INSECURE=1``).

A router reachable from other machines without a users file lets anyone there drive the
robot; a client connecting to another machine without credentials talks to such a router (or
is refused by a secure one). ``jde up`` had the check; ``jde-runtime --router tcp/0.0.0.0:P``
alone opened an unauthenticated router with no warning. Now every program refuses through
:func:`check_exposure` (called by ``settings_from_args``), and ``jde view --host`` through
:func:`check_listen_host` (its page has no login: whoever reaches it may send goals).
"""

from __future__ import annotations

import ipaddress

INSECURE_HINT = ("Use credentials (`jde secrets DIR`, then `jde up --secrets DIR` or a role's "
                 ".env file), or --insecure (env JDE_INSECURE=1) if the network is yours alone")


def is_loopback_host(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) is this machine only."""
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: another machine may reach it


def is_loopback(endpoint: str) -> bool:
    """Whether ``proto/host:port`` listens or connects on this machine only."""
    return is_loopback_host(endpoint.partition("/")[2].rpartition(":")[0])


def check_exposure(endpoint: str, *, host_router: bool, authenticated: bool,
                   insecure: bool) -> None:
    """ValueError for a session beyond loopback without authentication (a hosted router's
    users file, a client's user and password)."""
    if insecure or authenticated or is_loopback(endpoint):
        return
    if host_router:
        raise ValueError(f"--router {endpoint} would host a router other machines can reach "
                         f"without credentials: anyone there could drive the robot. "
                         f"{INSECURE_HINT}")
    raise ValueError(f"--router {endpoint} is another machine's router, and this process has "
                     f"no credentials (JDE_ZENOH_USER / JDE_ZENOH_PASSWORD). {INSECURE_HINT}")


def check_listen_host(host: str, insecure: bool) -> None:
    """ValueError for a page served beyond loopback (it has no login) without --insecure."""
    if not insecure and not is_loopback_host(host):
        raise ValueError(f"--host {host} serves the page to other machines, and it has no "
                         "login: anyone there could send goals. Use an SSH tunnel, or "
                         "--insecure if the network is yours alone")
