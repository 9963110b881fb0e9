"""Where and how many: the memory planning of a batch's areas across the machines of a Dask cluster.

Each area has an estimate from its area file alone
([`bvlos.workflow.estimate.memory_estimate`][bvlos.workflow.estimate.memory_estimate], an upper bound for its box). A
machine has a budget ([`MEMORY_FRACTION`][bvlos.workflow.placement.MEMORY_FRACTION] of its memory on a local cluster,
the sum of its workers' ``memory_limit`` on another: [`cluster_hosts`][bvlos.workflow.placement.cluster_hosts]) and
slots (its worker threads). The [`MemoryPlanner`][bvlos.workflow.placement.MemoryPlanner] starts an area on a machine
only while the estimates of the areas running there, its own included, stay within the budget, so two large areas are
never planned at once on one machine; an area larger than every budget runs alone on the largest machine.
[`local_cluster_size`][bvlos.workflow.placement.local_cluster_size] sizes the local cluster of a batch from the machine
and the estimates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from distributed import Client

#: Share of a local machine's memory the areas planned at once may take together.
MEMORY_FRACTION = 0.8


class MemoryPlanner:
    """Which machine may start an area now: a free slot, and the estimates of its running areas
    plus the new one within its budget. Pure bookkeeping; [`plan_batch`][bvlos.workflow.batch.plan_batch]
    submits.

    Parameters
    ----------
    hosts
        machine -> (memory budget in bytes, slots: the number of areas it may run at once).
    """

    def __init__(self, hosts: Mapping[str, tuple[float, int]]) -> None:
        if not hosts:
            raise ValueError("MemoryPlanner needs at least one host")
        self.budget = {h: float(b) for h, (b, _) in hosts.items()}
        self.slots = {h: int(s) for h, (_, s) in hosts.items()}
        self.used = dict.fromkeys(hosts, 0.0)
        self.running = dict.fromkeys(hosts, 0)

    def place(self, estimate: float) -> str | None:
        """The machine to start an area of ``estimate`` bytes on, or None to wait for one to finish.

        Among the machines with a free slot and room, the one with the most room left; an area
        larger than every budget goes to the largest machine once it runs nothing else.
        """
        free = [h for h in self.budget if self.running[h] < self.slots[h]]
        fits = [h for h in free if self.used[h] + estimate <= self.budget[h]]
        if fits:
            return max(fits, key=lambda h: self.budget[h] - self.used[h])
        largest = max(self.budget, key=lambda h: self.budget[h])
        if estimate > self.budget[largest] and self.running[largest] == 0 and self.slots[largest] > 0:
            return largest
        return None

    def fits(self, host: str, estimate: float) -> bool:
        """Whether ``host`` has a free slot and room for ``estimate`` more bytes (a mission task beside its area)."""
        return self.running[host] < self.slots[host] and self.used[host] + estimate <= self.budget[host]

    def start(self, host: str, estimate: float) -> None:
        """Reserve a slot and ``estimate`` bytes on ``host``."""
        self.used[host] += estimate
        self.running[host] += 1

    def finish(self, host: str, estimate: float) -> None:
        """Give back what `start` reserved."""
        self.used[host] -= estimate
        self.running[host] -= 1


def local_cluster_size(
    estimates: Sequence[int], workers: int | None, total_memory: int, cpus: int, *, parallel: int | None = None
) -> tuple[int, int]:
    """Workers and ``memory_limit`` per worker (bytes) of the local cluster of a batch.

    ``workers`` (default: ``cpus``) capped at ``parallel``, the most tasks that may run at once (default: the
    number of areas); each worker may use ``budget / workers``, or more when the largest area needs it (its
    estimate × 1.5, at most the whole budget): the [`MemoryPlanner`][bvlos.workflow.placement.MemoryPlanner] keeps the
    areas running at once within the budget.
    """
    budget = int(total_memory * MEMORY_FRACTION)
    n = max(1, min(workers or cpus, len(estimates) if parallel is None else parallel))
    largest = max(estimates, default=0)
    return n, int(min(budget, max(budget // n, 1.5 * largest)))


def cluster_hosts(client: Client, budget: float | None) -> tuple[dict[str, tuple[float, int]], dict[str, list[str]]]:
    """(budget, slots) and worker addresses per machine of a Dask cluster: the hosts of a
    [`MemoryPlanner`][bvlos.workflow.placement.MemoryPlanner].

    A machine's budget is the sum of its workers' ``memory_limit`` (unlimited without one), or ``budget`` for every
    machine when given; its slots are its workers' threads.
    """
    hosts: dict[str, tuple[float, int]] = {}
    addresses: dict[str, list[str]] = {}
    for address, w in client.scheduler_info(n_workers=-1)["workers"].items():
        host = w.get("host", address)
        limit = float(w.get("memory_limit") or math.inf)
        b, s = hosts.get(host, (0.0, 0))
        hosts[host] = (b + limit, s + int(w.get("nthreads", 1)))
        addresses.setdefault(host, []).append(address)
    if budget is not None:
        hosts = {h: (budget, s) for h, (_, s) in hosts.items()}
    return hosts, addresses
