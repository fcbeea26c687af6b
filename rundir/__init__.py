"""The run directory: its files, their readers and writers, its state.

The ground floor of the house: :mod:`workflow`, :mod:`analysis`, the
benchmarks and the tests read and write a run directory through this
package, which imports none of them.

* :mod:`.files`: the name and columns of every file (the public contract);
* :mod:`.formats`: one reader per format, each failing with
  :class:`~.formats.RunFileError` naming the file;
* :mod:`.state`: ``run.json``'s states, the run lock, the list of outputs;
* :mod:`.records`: ``derived.json`` and ``summary.json`` as validated
  dataclasses (:class:`~.records.Derived`, :class:`~.records.Summary`);
* :mod:`.atomic`: the one writer of every file the project rewrites;
* :class:`RunDir` (:mod:`.directory`): a run directory as one object, a
  typed reader for each file.
"""
__all__ = ["RunDir"]


def __getattr__(name):
    # on first use (PEP 562): the state and the names need no numpy or pandas,
    # and the command lines start without them
    if name == "RunDir":
        from .directory import RunDir
        return RunDir
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
