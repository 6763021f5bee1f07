"""Host CPU devices for the benchmarks: set before JAX starts, shard batches over them.

``XLA_FLAGS=--xla_force_host_platform_device_count=N`` makes XLA's CPU client
show N devices; a batch sharded over them runs as N independent programs. On
the 2-core development machine that was 1.5-2 times faster than one device
spreading each operation over both cores (measured with
``benchmarks/point_mass.py --host-devices 1`` against the default).
"""

from __future__ import annotations

import os
import sys


def configure_host_devices() -> int:
    """Read ``--host-devices N`` from the command line (default: one per core)
    and set XLA_FLAGS accordingly; call before importing jax."""
    count = os.cpu_count() or 1
    for i, arg in enumerate(sys.argv):
        if arg == "--host-devices" and i + 1 < len(sys.argv):
            count = int(sys.argv[i + 1])
        elif arg.startswith("--host-devices="):
            count = int(arg.split("=", 1)[1])
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()
    return count


def shard_batch(tree, batch: int):
    """Spread the leading (batch) axis of ``tree`` over the devices, when it divides evenly."""
    import jax
    from jax.sharding import AxisType, NamedSharding
    from jax.sharding import PartitionSpec as P

    n = jax.device_count()
    if n == 1 or batch % n:
        return tree
    mesh = jax.make_mesh((n,), ("batch",), axis_types=(AxisType.Auto,))
    return jax.device_put(tree, NamedSharding(mesh, P("batch")))
