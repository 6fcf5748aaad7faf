"""
What every command shares: one error line and exit status 2 for bad input, never a traceback.

``Parser`` is argparse's parser with its usage error in one line and a fixed width; ``add_jobs``,
``add_cluster`` and ``add_folder`` add the options commands share; ``finite``, ``positive`` and
``non_negative`` are option types that refuse NaN and inf (argparse's float takes them),
``at_least`` makes one of whole numbers (``count``: >= 1);
``checked_folder`` vets and claims a folder a command will write, ``checked_file`` vets a file
it will write, ``checked_parameter`` an option that sets a parameter of the table;
``warn_of`` says what is wrong with a bag a command works on (it goes on with what is intact);
``command`` runs a command's body, turning the project's errors into that one line, SIGTERM
into Ctrl-C's tidy end and a closed pipe (``omp-bag-info BAG | head``) into a quiet end;
``hold_signals`` lets a body that is ending tidily (omp-launch stopping its graph) finish
whatever Ctrl-C comes next.
"""

from __future__ import annotations

import argparse
import fcntl
import math
import os
from pathlib import Path
import signal
import sys
import textwrap
import threading
from typing import Callable

from omp_bag.errors import BagError
from omp_control.errors import ConfigError
from omp_control.parameters import spec_of

EXIT_FAILED = 1  # the run failed: a node failed, or the platform stopped and never drove again
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # Ctrl-C: 128 + SIGINT
WIDTH = 99  # [characters] usage and help wrap here, whatever the terminal's width (COLUMNS)


class _Formatter(argparse.HelpFormatter):
    """argparse's help formatter at the fixed WIDTH, breaking no name at its hyphen."""

    def __init__(self, prog: str):
        super().__init__(prog, width=WIDTH)

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(' '.join(text.split()), width, break_on_hyphens=False)


class _StoreOnce(argparse._StoreAction):
    """argparse's store, refusing an option given again with another value (which one held?)."""

    def __call__(self, parser, namespace, values, option_string=None):
        shown = _shown(values)  # compared as shown: nan is nan again
        given = parser.given.setdefault(self.dest, shown)
        if given != shown:
            raise argparse.ArgumentError(self, f'given twice, {given} then {shown}: give it once')
        super().__call__(parser, namespace, values, option_string)


def _shown(values) -> str:
    return ' '.join(map(repr, values)) if isinstance(values, list) else repr(values)


class Parser(argparse.ArgumentParser):
    """
    argparse's parser, whose usage errors are one line: ``prog: error: what``, exit 2.

    Its usage and help wrap at WIDTH, so that they read the same on every terminal (and in the
    documentation, which shows them). An option that takes one value, given twice with
    different values, is refused (argparse keeps the last: a typed line's first would be lost
    unseen); the same value again, and the options that add up (``--config``), are not.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, formatter_class=_Formatter, **kwargs)
        self.register('action', None, _StoreOnce)
        self.register('action', 'store', _StoreOnce)
        self.given: dict[str, str] = {}  # this parse's options: dest -> its first value, shown

    def parse_known_args(self, args=None, namespace=None):
        self.given = {}
        return super().parse_known_args(args, namespace)

    def error(self, message: str):
        self.exit(EXIT_USAGE, f'{self.prog}: error: {message}\n')


def finite(text: str) -> float:
    """Return the option's value as a finite number (argparse's float takes nan and inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a number, got {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be a finite number, got {text!r}')
    return value


def positive(text: str) -> float:
    """Return the option's value as a finite number > 0."""
    value = finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text!r}')
    return value


def past(start: float, what: str):
    """Return an option type: a duration [s] > ``start``, from which ``what`` is taken."""
    def duration(text: str) -> float:
        value = positive(text)
        if value <= start:
            raise argparse.ArgumentTypeError(
                f'must be more than {start:g} s ({what} from {start:g} s), got {text!r}')
        return value

    return duration


def non_negative(text: str) -> float:
    """Return the option's value as a finite number >= 0."""
    value = finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text!r}')
    return value


def at_least(low: int) -> Callable[[str], int]:
    """Return an option type: a whole number >= ``low`` (a count of runs, rounds, workers)."""
    def whole(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be a whole number, got {text!r}') from None
        if value < low:
            raise argparse.ArgumentTypeError(f'must be >= {low}, got {value}')
        return value
    return whole


count = at_least(1)  # an option type: how many runs, rounds, laps or workers


def checked_folder(option: str, path: Path, may_hold: bool = False,
                   of_run: Path | None = None) -> Path:
    """
    Claim ``path`` as this run's output folder and return it, else raise ConfigError.

    The folder may not exist yet, but nothing on its way may be a file nor another run's folder
    (RUN_MARKS; ``of_run``: the run whose folder it may lie in, as omp-plot's figures of the
    run it plots); an existing folder must be empty unless ``may_hold``. The claim is atomic: the
    folder is made and locked (CLAIM, an flock the kernel drops when the process ends however
    it ends), so a second run into the same folder, started at the same moment, is refused.
    ``command`` releases the claims of its body when it ends, and removes a folder it made
    that is still empty.
    """
    if path.exists() and not path.is_dir():
        raise ConfigError(option, f'{path} exists and is not a folder')
    _no_file_on_the_way(option, path)
    _not_in_a_run(option, path, of_run)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        created = _make(path)
    except OSError as err:
        raise ConfigError(option, f'cannot make {path}: {err.strerror or err}') from None
    claim = _lock(option, path, created)
    if not may_hold and any(item.name != CLAIM for item in path.iterdir()):
        _release(claim)
        raise ConfigError(option, f'{path} exists and is not empty')
    _CLAIMS.append(claim)
    return path


def _no_file_on_the_way(option: str, path: Path) -> None:
    """Raise ConfigError if the nearest existing parent of ``path`` is a file."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(option, f'{parent} is a file, not a folder')
            break


def _not_in_a_run(option: str, path: Path, of_run: Path | None) -> None:
    """Raise ConfigError if a folder on the way to ``path`` is a run's (but ``of_run``)."""
    own = None if of_run is None else of_run.resolve()
    for parent in path.resolve().parents:
        if parent == own:
            continue
        mark = next((name for name in RUN_MARKS if (parent / name).exists()), None)
        if mark is not None:
            raise ConfigError(option, f'{path} is inside {parent}, the folder of another run '
                                      f'(it holds {mark})')


def checked_file(option: str, path: Path, overwrite: bool | None = None,
                 of_run: Path | None = None) -> Path:
    """
    Return ``path``, a file a command will write, else raise ConfigError.

    It may not be a folder, nor exist already unless ``overwrite`` (None: the command has no
    --overwrite); nothing on its way may be a file (its folder is made when it is written),
    nor another run's folder, as for checked_folder (``of_run``: the run whose folder it may
    lie in, as omp-animate's video of the run it draws).
    """
    if path.is_dir():
        raise ConfigError(option, f'{path} is a folder, not a file')
    if path.exists() and not overwrite:
        hint = '' if overwrite is None else ' (--overwrite replaces it)'
        raise ConfigError(option, f'{path} exists{hint}')
    _no_file_on_the_way(option, path)
    _not_in_a_run(option, path, of_run)
    return path


def checked_parameter(option: str, name: str, value):
    """Return ``value`` checked as the parameter ``name``; its ConfigError names ``option``."""
    try:
        return spec_of(name).check(value)
    except ConfigError as err:
        raise ConfigError(option, err.message) from None


CLAIM = '.omp-run'  # the lock file of a folder a run is writing (see checked_folder)
RUN_MARKS = (CLAIM, 'summary.json')  # a run's folder holds one: being written, or written
_CLAIMS: list[tuple[Path, int, bool]] = []  # this process's claims: folder, lock fd, made


def _make(path: Path) -> bool:
    try:
        path.mkdir()
    except FileExistsError:
        return False
    return True


def _lock(option: str, path: Path, created: bool) -> tuple[Path, int, bool]:
    """Take the folder's lock, or raise ConfigError if another live run holds it."""
    lock = path / CLAIM
    while True:
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors='replace').strip() or 'unknown'
            os.close(fd)
            raise ConfigError(option, f'{path} is being written by another run '
                                      f'(process {holder})') from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:  # its last holder let it go as we took it: take a new one
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f'{os.getpid()}\n'.encode())
            return path, fd, created
        os.close(fd)


def _release(claim: tuple[Path, int, bool]) -> None:
    path, fd, created = claim
    (path / CLAIM).unlink(missing_ok=True)
    os.close(fd)
    try:
        if created and not any(path.iterdir()):
            path.rmdir()
    except OSError:  # gone, or filled meanwhile: either way not ours to remove
        pass


def release_claims() -> None:
    """Let go of every output folder this process claimed (see checked_folder)."""
    while _CLAIMS:
        _release(_CLAIMS.pop())


def add_jobs(parser: argparse.ArgumentParser) -> None:
    """Add ``--jobs N``, the worker processes of a command (one a core by default)."""
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1, metavar='N',
                        help='worker processes (default: one a core)')


def add_cluster(parser: argparse.ArgumentParser) -> None:
    """Add ``--cluster local|ADDRESS``: the runs on Dask's scheduler (omp_studies.engine)."""
    parser.add_argument('--cluster', metavar='local|ADDRESS',
                        help="run on Dask's distributed scheduler: local (a LocalCluster of "
                        '--jobs workers) or a scheduler address (tcp://host:8786)')


def add_out_file(parser: argparse.ArgumentParser, what: str, metavar: str = 'FILE') -> None:
    """Add ``--out FILE`` and ``--overwrite``, for a command writing one file (checked_file)."""
    parser.add_argument('--out', required=True, metavar=metavar, help=what)
    parser.add_argument('--overwrite', action='store_true', help=f'replace {metavar} if it exists')


def add_folder(parser: argparse.ArgumentParser, what: str = 'folder to write',
               no_figures: str = 'write no PNG figures') -> None:
    """Add ``--out DIR``, ``--overwrite`` and ``--no-figures``, for a command writing a folder."""
    parser.add_argument('--out', required=True, metavar='DIR', help=what)
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the folder whole if it holds anything already')
    parser.add_argument('--no-figures', action='store_true', help=no_figures)


def warn_of(prog: str, reader) -> None:
    """Say on stderr, a line each, what is wrong with the bag a command works on."""
    for problem in reader.problems():
        print(f'{prog}: warning: {problem}', file=sys.stderr, flush=True)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Ctrl-C would be: a command ends the same tidy way."""


ENDING = (signal.SIGTERM, signal.SIGHUP)  # the signals that end a command as Ctrl-C does
_TERMINATIONS: list[int] = []  # the ENDING signals the running command got


def _terminated(signum, frame):
    _TERMINATIONS.append(signum)
    raise Terminated()


HELD = (signal.SIGINT, *ENDING)  # the signals hold_signals holds off


def hold_signals(prog: str) -> None:
    """
    Let Ctrl-C, SIGTERM and SIGHUP no longer stop the running command, until it ends.

    For a command already ending tidily (a graph being stopped, its folder written): a second
    Ctrl-C would break that off half-way, with a traceback and a folder missing its summary.
    Each such signal is one line on stderr instead; SIGKILL still ends the command at once.
    ``command`` gives the handlers back when the body returns. The line goes straight to file
    descriptor 2: the handler can run inside a write to sys.stderr (one to a full pipe that
    the signal interrupted), whose buffer that write holds, and a print there raised
    "reentrant call" out of the stop.
    """
    if threading.current_thread() is not threading.main_thread():
        return

    def finishing(signum, frame):
        line = (f'{prog}: stopping; {signal.Signals(signum).name} waits until the stop is done '
                '(SIGKILL ends it at once)\n')
        try:
            os.write(2, line.encode())
        except OSError:  # no stderr left to say it on: the stop goes on all the same
            pass
    for sig in HELD:
        signal.signal(sig, finishing)


def command(prog: str, body: Callable[[], int]) -> int:
    """
    Run a command's body; its exit status (2 with one line for the project's errors).

    SIGTERM (or SIGHUP: its terminal gone) ends the body as Ctrl-C does (its workers ended,
    nothing half-written left), with the status of a process that signal ended (128 + it: 143
    for SIGTERM) where Ctrl-C gives 130. A Ctrl-C the body does not take itself is one line,
    ``prog: interrupted``, and 130, not a traceback.
    """
    _TERMINATIONS.clear()
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {sig: signal.getsignal(sig) for sig in HELD} if main_thread else {}
    for sig in ENDING if main_thread else ():
        signal.signal(sig, _terminated)
    try:
        code = body()
        return 128 + _TERMINATIONS[0] if code == EXIT_INTERRUPTED and _TERMINATIONS else code
    except Terminated:
        print(f'{prog}: terminated', file=sys.stderr, flush=True)
        return 128 + _TERMINATIONS[0]
    except KeyboardInterrupt:  # Ctrl-C where the body does not end it itself (reading a bag)
        print(f'{prog}: interrupted', file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except (ConfigError, BagError) as err:
        print(f'{prog}: error: {err}', file=sys.stderr, flush=True)
        return EXIT_USAGE
    except BrokenPipeError:  # the reader went away (``| head``): nothing more to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    finally:
        release_claims()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
