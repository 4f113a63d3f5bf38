"""What a planning command writes besides its table: the pictures (``--plot DIR``) and the document (``--json``)."""
from __future__ import annotations

from kdh_kb.documents.contract import dumps


def plot_and_print_json(task, doc, args, command):
    """Draw the command's pictures when asked, and print its JSON document when asked.

    Parameters
    ----------
    task : Task
    doc : dict
        The command's document (``success`` says whether it found an answer).
    args : argparse.Namespace
        With ``plot`` (a folder or None) and ``json`` (bool).
    command : str
        The command's name, which chooses the pictures (``plan``, ``optimize``, ``simulate``).

    Returns
    -------
    int or None
        The exit code (0 an answer, 1 none) when the document was printed, else None: the command then
        prints its table.
    """
    if args.plot:
        from kdh_kb.viz.plots import write_plots
        write_plots(task, doc, args.plot, command)
    if args.json:
        print(dumps(doc))
        return 0 if doc["success"] else 1
    return None
