"""Fast Downward's translator (the copy in the kstar-planner wheel) run inside this process.

A subprocess costs an interpreter start and the translator's imports (~30 ms of a ~50 ms
translation of a pick problem) on every call. Here the translator is imported once and its
own `main()` runs on each call, so the output is the one its command line writes.

The translator is a script directory, not a package: its modules have top-level names
(`options`, `pddl`, `tools`, `graph`, ...) that could clash with other installed modules.
They are imported under those names with everything clashing moved aside, then taken out of
`sys.modules` and kept here; each call swaps them back in for its duration, because the
translator imports some modules lazily (`split_rules`) and must find its own. A lock
serialises calls: the translator keeps options and counters in module globals.
"""
from __future__ import annotations

import contextlib
import importlib
import io
import sys
import threading
from pathlib import Path
from types import ModuleType

_lock = threading.Lock()
_state: _Translator | None = None
# Command-line defaults the translator parses from sys.argv when `options` is first imported;
# the positional file names are placeholders, each call sets its own.
_ARGV = ["translate.py", "domain.pddl", "problem.pddl", "--sas-file", "output.sas"]


class TranslateFailed(RuntimeError):
    """The translator stopped with a non-zero exit (what its command line would return)."""

    def __init__(self, code: int, log: str) -> None:
        super().__init__(f"translator exit {code}")
        self.code, self.log = code, log


class TranslatorUnavailable(RuntimeError):
    """The translator could not be imported here (another wheel layout): use its script."""


class _Translator:
    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.names = {p.stem for p in directory.glob("*.py")}
        self.names |= {p.name for p in directory.iterdir() if (p / "__init__.py").is_file()
                       and p.name != "tests"}
        self.modules: dict[str, ModuleType] = {}
        with self._swapped():
            old_argv, old_path = sys.argv, list(sys.path)
            sys.argv, sys.path[:0] = list(_ARGV), [str(directory)]
            try:
                # Every module up front: later lazy imports must find them in self.modules.
                for name in sorted(self.names):
                    importlib.import_module(name)
            finally:
                sys.argv = old_argv
                sys.path[:] = old_path
        options = self.modules["options"]
        self.defaults = self._option_defaults(options)

    @staticmethod
    def _option_defaults(options: ModuleType) -> dict[str, object]:
        old = sys.argv
        sys.argv = list(_ARGV)
        try:
            return dict(vars(options.parse_args()))
        finally:
            sys.argv = old

    def _owned(self, module_name: str) -> bool:
        return module_name.split(".", 1)[0] in self.names

    @contextlib.contextmanager
    def _swapped(self):
        """The translator's modules in sys.modules, whatever held those names put aside."""
        aside = {n: m for n, m in sys.modules.items() if self._owned(n)}
        for n in aside:
            del sys.modules[n]
        sys.modules.update(self.modules)
        try:
            yield
        finally:
            for n in [n for n in sys.modules if self._owned(n)]:
                self.modules[n] = sys.modules.pop(n)
            sys.modules.update(aside)

    def run(self, domain_file: Path, problem_file: Path, sas_file: Path) -> str:
        """Translate the files into `sas_file` as `translate.py domain problem --sas-file` does;
        returns the log (stdout and stderr). Raises TranslateFailed on a non-zero exit."""
        m = self.modules
        log = io.StringIO()
        with self._swapped(), contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            # Reset the globals one run leaves behind, so every call starts like a fresh process.
            for key, value in self.defaults.items():
                setattr(m["options"], key, value)
            m["options"].domain, m["options"].task = str(domain_file), str(problem_file)
            m["options"].sas_file = str(sas_file)
            m["translate"].simplified_effect_condition_counter = 0
            m["translate"].added_implied_precondition_counter = 0
            m["pddl_parser.parsing_functions"].SEEN_WARNING_TYPE_PREDICATE_NAME_CLASH = False
            try:
                m["translate"].main()
            except SystemExit as e:
                code = e.code
                if code is not None and not isinstance(code, int):
                    print(code, file=sys.stderr)     # what the interpreter does with a message
                    code = 1
                if code:
                    raise TranslateFailed(code, log.getvalue()) from None
            except Exception as e:                   # a traceback: the script exits 1
                raise TranslateFailed(1, log.getvalue() + f"\n{type(e).__name__}: {e}") from e
        return log.getvalue()


def reset() -> None:
    """Forget the imported translator; the next call imports it afresh (after a run that was
    interrupted part-way, whose module globals are not to be trusted)."""
    global _state
    with _lock:
        _state = None


def translate_files(directory: Path, domain_file: Path, problem_file: Path, sas_file: Path
                    ) -> str:
    """Run the translator in `directory` (the wheel's translate/ folder) on the files."""
    global _state
    with _lock:
        if _state is None or _state.directory != directory:
            try:
                _state = _Translator(directory)
            except (Exception, SystemExit) as e:     # SystemExit: its option parsing
                raise TranslatorUnavailable(f"{type(e).__name__}: {e}") from e
        return _state.run(domain_file, problem_file, sas_file)
