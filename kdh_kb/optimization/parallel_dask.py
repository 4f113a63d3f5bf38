"""The Dask path of the parallel search (:mod:`parallel_search`): chunks of cells searched on a cluster.

Each worker keeps one :class:`ChunkSearcher` actor, made on the first search and kept while the client lives,
and a search sends each actor its whole chunk.  What a small search pays on Dask is the trip of the chunk,
not the search, and three things make that trip dear (``kdh-plan bench --case parallel-search``):

- a task passes through the scheduler, whose batched streams hold a message up to 10 ms behind the one
  before: an actor call does not;
- an actor call from a client that is not set ``direct_to_workers`` is relayed by the scheduler, which opens
  a new connection to the worker for every call: the search calls the actor's worker itself, on the
  client's kept connections, where the client is set ``direct_to_workers=True`` or, not set, the worker is
  on this machine (a loopback or in-process address); elsewhere, or set False, the scheduler relays as
  before (it may be the only way in);
- Dask serialises every argument on its own (each array of the chunk a frame of its own, each checked for
  compression, each of the answer's arrays again): the chunk and its answer travel as one pickle each,
  a small chunk's inside the call's message rather than as a frame of its own;
- the actor's methods run in a thread of their own, a hand-over each way: a chunk smaller than
  :data:`ON_LOOP_BELOW` (a search of milliseconds) is searched on the worker's event loop instead.

A chunk whose actor is lost (its worker died or no longer holds it) is searched again as an ordinary task,
which the scheduler gives to a worker that lives.  Rows larger than :data:`SCATTER_BYTES` are sent once to
every worker and searched as tasks, their answers taken as they arrive.
"""
from __future__ import annotations

import asyncio
import pickle

from kdh_kb.optimization.parallel_search import IN_PROCESS_BELOW, search_chunk, search_size

SCATTER_BYTES = 1 << 20   # rows larger than this go to the Dask workers once; smaller ones ride with the calls
ON_LOOP_BELOW = IN_PROCESS_BELOW   # a chunk smaller than this (search_size) is searched on the worker's event loop
LOCAL_SCHEMES = ("inproc://", "tcp://127.", "tcp://localhost:", "tcp://[::1]:", "tls://127.", "ucx://127.")


class ChunkSearcher:
    """A Dask actor on one worker that searches the chunks it is sent (:func:`search_chunk`)."""

    def search(self, payload):
        """:func:`search_chunk` on this worker, its arguments and its answer each one pickle.

        Parameters
        ----------
        payload : bytes
            The pickled tuple of :func:`search_chunk`'s arguments.

        Returns
        -------
        bytes
            The pickled list of per-cell results of :func:`search_chunk`.
        """
        return pickle.dumps(search_chunk(*pickle.loads(payload)), protocol=pickle.HIGHEST_PROTOCOL)

    async def search_on_loop(self, payload):
        """:meth:`search` on the worker's event loop, not in the actor's thread: for a chunk of a few
        milliseconds, which then holds the loop no longer than that and saves the hand-over to the thread and
        back.

        Parameters
        ----------
        payload : bytes
            As for :meth:`search`: the chunk's arguments, one pickle.

        Returns
        -------
        bytes
            As from :meth:`search`: the chunk's answer, one pickle.
        """
        return self.search(payload)


_ACTORS: dict = {}     # (client id, worker address) -> a ChunkSearcher actor, kept while the client lives


def _searchers(client, n):
    """n (key, actor) pairs on the client's workers (round robin), the actors made on first use and kept: a
    search that finds enough kept actors for its chunks does not ask the scheduler for its workers."""
    kept = sorted(key for key in _ACTORS if key[0] == client.id)
    if len(kept) < n:
        workers = sorted(client.scheduler_info()["workers"])
        kept = [(client.id, w) for w in workers[:n]]
    keys = [kept[j % len(kept)] for j in range(n)]
    new = sorted({key for key in keys if key not in _ACTORS})
    if new:                  # made together: one round trip, not one each (and none when all are kept)
        made = [client.submit(ChunkSearcher, actor=True, workers=[key[1]], allow_other_workers=False, pure=False)
                for key in new]
        _ACTORS.update(zip(new, client.gather(made)))
    return [(key, _ACTORS[key]) for key in keys]


def goes_direct(client, address):
    """Whether the search calls the worker at ``address`` itself rather than through the scheduler.

    Parameters
    ----------
    client : distributed.Client
        The client of the search.
    address : str
        The worker's address.

    Returns
    -------
    bool
        The client's ``direct_to_workers`` where it is set (True or False); not set, whether the worker is on
        this machine or in this process.

    >>> [goes_direct(type("C", (), {"direct_to_workers": d})(), "tcp://127.0.0.1:40123") for d in (None, False)]
    [True, False]
    """
    direct = getattr(client, "direct_to_workers", None)
    return address.startswith(LOCAL_SCHEMES) if direct is None else bool(direct)


def _lost(actor):
    """Whether the client already knows the actor's worker is gone (its future no longer finished)."""
    future = getattr(actor, "_future", None)
    return future is not None and future.status not in ("finished", "pending")


async def _direct_calls(client, calls):
    """The answers (bytes, or the exception raised) of the ChunkSearcher methods named in ``calls`` (address,
    actor, method, payload), all sent at once on the client's kept connections to the workers."""
    from distributed.protocol import to_serialize

    async def one(address, actor, method, payload):
        arg = payload if len(payload) < SCATTER_BYTES else to_serialize(payload)    # small: in the message itself
        reply = await client.rpc(address).actor_execute(function=method, actor=actor.key, args=[arg], kwargs={})
        if reply["status"] != "OK":
            raise reply["exception"]
        return reply["result"]

    return await asyncio.gather(*(one(*call) for call in calls), return_exceptions=True)


def _actor_answers(client, calls):
    """The answer of each (address, actor, method, payload) of ``calls``: bytes, or None where the actor is lost."""
    direct = [j for j, (address, actor, _, _) in enumerate(calls) if goes_direct(client, address) and not _lost(actor)]
    answers = [None] * len(calls)
    if direct:
        for j, reply in zip(direct, client.sync(_direct_calls, client, [calls[j] for j in direct])):
            answers[j] = None if isinstance(reply, BaseException) else reply
    relayed = []
    for j, (_, actor, method, payload) in enumerate(calls):
        if j not in direct and not _lost(actor):
            try:
                relayed.append((j, getattr(actor, method)(payload)))
            except Exception:      # the handle itself knows its worker is lost
                pass
    for j, call in relayed:
        try:
            answers[j] = call.result()
        except Exception:          # the actor's worker is gone (any other error comes back from the task)
            pass
    return answers


def dask_chunks(chunks, args, client):
    """Yield the per-cell results of every chunk searched on the Dask workers.

    Parameters
    ----------
    chunks : list of list of (int, (m, n) array)
        The chunks: each a list of cells, a cell its index and its start points.
    args : tuple
        ``(A_s, b_s, step, tol, max_iter, kernel)``, the other arguments of :func:`search_chunk`.
    client : distributed.Client
        The client of the cluster.

    Yields
    ------
    tuple
        Per cell, as :func:`search_chunk`: in chunk order from the actors, as they arrive from tasks.
    """
    from distributed import as_completed

    A_s, b_s = args[0], args[1]
    if A_s.nbytes + b_s.nbytes > SCATTER_BYTES:      # sent once to every worker, not with every task
        A_s, b_s = client.scatter([A_s, b_s], broadcast=True, hash=False)   # fresh keys per search
        futures = [client.submit(search_chunk, A_s, b_s, chunk, *args[2:], pure=False) for chunk in chunks]
        for _, result in as_completed(futures, with_results=True):
            yield from result
        return
    searchers = _searchers(client, len(chunks))
    payloads = [pickle.dumps((A_s, b_s, chunk, *args[2:]), protocol=pickle.HIGHEST_PROTOCOL) for chunk in chunks]
    methods = ["search_on_loop" if search_size(sum(len(X) for _, X in chunk), A_s.shape) < ON_LOOP_BELOW else "search"
               for chunk in chunks]
    answers = _actor_answers(client, [(key[1], actor, method, p)
                                      for (key, actor), method, p in zip(searchers, methods, payloads)])
    for chunk, (key, _), answer in zip(chunks, searchers, answers):
        if answer is None:         # lost: made anew next time; this chunk searched as a task
            _ACTORS.pop(key, None)
            yield from client.submit(search_chunk, A_s, b_s, chunk, *args[2:], pure=False).result()
        else:
            yield from pickle.loads(answer)
