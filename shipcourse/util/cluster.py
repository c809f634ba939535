"""Ray, started locally or joined, for the training sweeps and the distributed benchmark."""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator
from typing import Any

from .cli import positive_float

#: Seconds to wait for a cluster at ``--ray-address`` to answer (``--ray-timeout``).
CONNECT_TIMEOUT = 5.0


def add_ray_timeout_option(parser: Any) -> None:
    """``--ray-timeout SECONDS`` on ``parser`` (or an argument group): the one declaration that
    train.py and evaluate.py share."""
    parser.add_argument(
        "--ray-timeout",
        type=positive_float,
        default=CONNECT_TIMEOUT,
        metavar="SECONDS",
        help="how long to wait for the cluster at --ray-address to answer before giving up "
        f"(default {CONNECT_TIMEOUT:g})",
    )


def check_ray_address(address: str | None, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse a ``host:port`` (or ``ray://host:port``) where nothing accepts a connection within
    ``timeout`` seconds: Ray itself retries for minutes. ``None``, ``local`` and ``auto`` (Ray
    finds a running instance itself, or says at once that there is none) are not probed. Called
    before anything is written, so a refused address leaves nothing behind."""
    if address in (None, "local", "auto"):
        return
    target = address.removeprefix("ray://")
    host, sep, port_text = target.rpartition(":")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not sep or not host or not 0 < port < 65536:
        raise ValueError(
            f"--ray-address {address!r}: expected HOST:PORT (e.g. 10.0.0.1:6379), 'auto' or 'local'"
        )
    try:
        with socket.create_connection((host.strip("[]"), port), timeout=timeout):
            pass
    except OSError as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else exc.strerror or str(exc)
        raise ValueError(
            f"--ray-address {address!r}: nothing answers at {host}:{port} within "
            f"{timeout:g} s ({reason}); start the cluster with 'ray start --head' there, or "
            "leave out --ray-address"
        ) from None


@contextlib.contextmanager
def ray_session(address: str | None) -> Iterator[Any]:
    """The ``ray`` module with a connected session: a new local instance on this machine's cores
    (``address`` None or ``"local"``) or the cluster at ``address``; shut down afterwards unless it was already
    running (then it is used as it is). No Ray installed, or no cluster there: ``ValueError``."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            "this needs Ray: pip install -e '.[train,ray]' (see docs/scale-out.md)"
        ) from None
    if ray.is_initialized():
        yield ray
        return
    if address in (None, "local"):
        # A fresh local instance even if RAY_ADDRESS points elsewhere; no dashboard, and the
        # workers' output stays out of the driver's terminal.
        ray.init(address="local", include_dashboard=False, log_to_driver=False,
                 logging_level="WARNING")  # fmt: skip
    else:
        check_ray_address(address)
        try:
            ray.init(address=address, log_to_driver=False, logging_level="WARNING")
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise ValueError(f"--ray-address {address!r}: cannot join the cluster: {exc}") from None
    try:
        yield ray
    finally:
        ray.shutdown()
