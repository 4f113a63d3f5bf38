"""The steps of a simulate document as they are made: kept in a list, or spooled to a temporary file and
written out with the document, so that memory stays flat in the number of steps.

- :class:`StepRecorder` is where a run's step records go: it keeps the summary figures (largest contact
  residuals, smallest cone margin) and hands every record on to its sinks;
- :class:`StepSpool` is a sink that writes each record as one JSON line to a temporary file and reads
  them back one at a time when the document is written (:func:`write_document`);
- :class:`NoSteps` is a sink that keeps nothing (the figures and the events are all a caller needs).
"""
from __future__ import annotations

import json
import tempfile

from kdh_kb.documents.contract import jsonable, nan_paths, refuse_nan_success

NAN_LIMIT = 5       # NaN places named in a refused document (as :func:`nan_paths`)


class StepStats:
    """The summary figures of the steps seen so far."""

    def __init__(self):
        self.max_residual_position = None
        self.max_residual_normal = None
        self.min_margin = None

    def add(self, rec):
        """Take one step record into the figures.

        Parameters
        ----------
        rec : dict
            A step record: ``residuals`` (per finger, ``position`` and ``normal``) and ``margins`` (None
            when no forces were computed).
        """
        for r in rec["residuals"]:
            self.max_residual_position = _max(self.max_residual_position, r["position"])
            self.max_residual_normal = _max(self.max_residual_normal, r["normal"])
        if rec["margins"] is not None:
            for m in rec["margins"]:
                self.min_margin = m if self.min_margin is None else min(self.min_margin, m)

    def figures(self):
        """max_residual_position, max_residual_normal, min_margin (None without steps or margins).

        Returns
        -------
        dict
        """
        return {"max_residual_position": self.max_residual_position,
                "max_residual_normal": self.max_residual_normal, "min_margin": self.min_margin}


def _max(a, b):
    return b if a is None else max(a, b)


class StepRecorder:
    """Where a run's step records go: the summary figures kept (``stats``), every record passed to ``sinks``
    (anything with ``append``) in order."""

    def __init__(self, *sinks):
        self.stats = StepStats()
        self.sinks = sinks

    def append(self, rec):
        """Take one step record into the figures and hand it to every sink.

        Parameters
        ----------
        rec : dict
            A step record.
        """
        self.stats.add(rec)
        for sink in self.sinks:
            sink.append(rec)


class NoSteps(list):
    """A sink that keeps no step (an empty ``steps`` list)."""

    def append(self, rec):
        """Drop one step record.

        Parameters
        ----------
        rec : dict
        """


class StepSpool(list):
    """Step records spooled to a temporary file, one JSON line each (numpy-free, inf as null), and read
    back one at a time when iterated: the ``steps`` of a document written by :func:`write_document`.

    A list to the JSON encoder (which iterates it); the records themselves are not held in memory.
    ``nan_at`` names the NaN numbers of the records (at most ``NAN_LIMIT``), which the JSON text no longer
    shows."""

    def __init__(self):
        super().__init__()
        self._file = tempfile.TemporaryFile("w+", encoding="utf-8")
        self._n = 0
        self.nan_at = []

    def append(self, rec):
        """Write one step record as a JSON line, after noting its NaN places.

        Parameters
        ----------
        rec : dict
            A step record (numpy values allowed; inf written as null).
        """
        if len(self.nan_at) < NAN_LIMIT:
            self.nan_at += nan_paths(rec, f"steps[{self._n}]", NAN_LIMIT - len(self.nan_at))
        self._file.write(json.dumps(jsonable(rec), allow_nan=False))
        self._file.write("\n")
        self._n += 1

    def __len__(self):
        return self._n

    def __iter__(self):
        self._file.flush()
        self._file.seek(0)
        for line in self._file:
            yield json.loads(line)
        self._file.seek(0, 2)

    def close(self):
        """Close (and so delete) the temporary file."""
        self._file.close()


def nan_places(doc):
    """The NaN places of a document (:func:`nan_paths`, at most ``NAN_LIMIT``), those of spooled steps from
    the spool's record.

    Parameters
    ----------
    doc : dict
        A document whose values may be StepSpools.

    Returns
    -------
    list of str
        Key paths such as ``steps[3].margins[1]``.
    """
    where = []
    for k, v in doc.items():   # in the document's order, as nan_paths walks it
        where += v.nan_at if isinstance(v, StepSpool) else nan_paths(v, str(k))
    return where[:NAN_LIMIT]


def write_document(doc, fp):
    """Write ``doc`` to ``fp`` as :func:`kdh_kb.documents.contract.dumps` writes it (the same text), the
    steps of a :class:`StepSpool` read back one record at a time; a success holding a NaN is turned into a
    failure first.

    Parameters
    ----------
    doc : dict
        Changed in place by the NaN check.
    fp : writable text stream
    """
    refuse_nan_success(doc, nan_places)
    out = {str(k): v if isinstance(v, StepSpool) else jsonable(v) for k, v in doc.items()}
    json.dump(out, fp, indent=1, allow_nan=False)
