"""``rp debug FILE``: the debugger's terminal front end, a command loop on standard input.

Design: a :class:`Terminal` is the engine's :class:`~rplang.debug.engine.Frontend`.
When the run stops it prints where (execution, file:line, routine, the line's
text) and reads commands until one goes on; each command is a method of its
own, found through :data:`COMMANDS` (aliases beside the names). A command the
debugger cannot carry out prints one line saying why and the prompt returns.
When standard input is not a terminal (a script, a test, a docs example) each
command is echoed after the prompt, so the output reads as a session. The end
of the input quits (the robot stops: a forgotten script never runs it on).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import IO

from rplang.debug.engine import DebugError, Debugger, Quit, format_value
from rplang.messages import counted

HELP = """\
  break LINE|ROUTINE [if COND]  stop there (when COND holds)      delete N   remove breakpoint N
  breaks                        list the breakpoints
  step (s)                      to the next line, into calls      next (n)   to the next line here
  finish (f)                    out of this routine               continue (c)  on to a breakpoint
  run N                         on to the start of execution N
  print (p) EXPR                an rp expression here (no side effects)
  where (bt)                    the call stack                    pose       HERE in every frame
  calib M                       mapping M: S, s_ref, the estimate, the last decision
  quit (q)                      stop the robot and end the run"""


class Terminal:
    """Reads commands from ``inp``, writes to ``out``; ``echo`` repeats each command after the prompt."""

    def __init__(self, inp: IO[str], out: IO[str], *, echo: bool = False) -> None:
        self.inp, self.out, self.echo = inp, out, echo

    def write(self, line: str) -> None:
        self.out.write(line + "\n")

    def poll(self, debugger: Debugger) -> None:
        """Nothing arrives while the run goes on (Ctrl-C interrupts it as in rp run)."""

    def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
        frame = debugger.frames()[0]
        span = frame.span
        why = {"entry": "stopped at the start", "breakpoint": detail, "execution": "at its start"}.get(reason, "")
        self.write(
            f"execution {debugger.execution}, {span.file}:{span.line} in {frame.routine}" + (f" ({why})" if why else "")
        )
        self.write(f"  {span.line} | {debugger.source_line(span)}")
        while True:
            self.out.write("(rp) ")
            self.out.flush()
            line = self.inp.readline()
            if not line:
                self.write("quit (end of input)")
                raise Quit
            line = line.strip()
            if self.echo:
                self.write(line)
            if not line:
                continue
            word, _, rest = line.partition(" ")
            command = COMMANDS.get(word.lower())
            if command is None:
                self.write(f"unknown command '{word}' (help lists them)")
                continue
            try:
                if command(self, debugger, rest.strip()):
                    return
            except DebugError as error:
                self.write(f"error: {error}")

    # ---- commands: each returns True to go on running
    def do_break(self, debugger: Debugger, rest: str) -> bool:
        where, _, condition = rest.partition(" if ")
        if not where:
            raise DebugError("break needs a line number or a routine's name")
        bp = debugger.add_breakpoint(where, condition.strip() or None)
        self.write(f"{bp}")
        return False

    def do_delete(self, debugger: Debugger, rest: str) -> bool:
        if not rest.isdigit():
            raise DebugError("delete needs a breakpoint's number (breaks lists them)")
        self.write(f"deleted {debugger.delete_breakpoint(int(rest))}")
        return False

    def do_breaks(self, debugger: Debugger, rest: str) -> bool:
        for bp in debugger.breakpoints.values():
            self.write(f"{bp} (hit {counted(bp.hits, 'time')})")
        if not debugger.breakpoints:
            self.write("no breakpoints")
        return False

    def _resume(self, debugger: Debugger, how: str, rest: str) -> bool:
        if rest:
            raise DebugError(f"{how} takes nothing after it")
        debugger.resume(how)
        return True

    def do_step(self, debugger: Debugger, rest: str) -> bool:
        return self._resume(debugger, "step", rest)

    def do_next(self, debugger: Debugger, rest: str) -> bool:
        return self._resume(debugger, "next", rest)

    def do_finish(self, debugger: Debugger, rest: str) -> bool:
        return self._resume(debugger, "finish", rest)

    def do_continue(self, debugger: Debugger, rest: str) -> bool:
        return self._resume(debugger, "continue", rest)

    def do_run(self, debugger: Debugger, rest: str) -> bool:
        if not rest.isdigit():
            raise DebugError("run needs an execution's number")
        debugger.run_to(int(rest))
        return True

    def do_print(self, debugger: Debugger, rest: str) -> bool:
        if not rest:
            raise DebugError("print needs an expression")
        self.write(format_value(debugger.evaluate(rest)))
        return False

    def do_where(self, debugger: Debugger, rest: str) -> bool:
        for frame in debugger.frames():
            self.write(f"{frame}: {debugger.source_line(frame.span)}")
        return False

    def do_pose(self, debugger: Debugger, rest: str) -> bool:
        for line in debugger.pose_lines():
            self.write(line)
        return False

    def do_calib(self, debugger: Debugger, rest: str) -> bool:
        if not rest:
            raise DebugError("calib needs a mapping's name")
        for line in debugger.calib_lines(rest):
            self.write(line)
        return False

    def do_help(self, debugger: Debugger, rest: str) -> bool:
        self.write(HELP)
        return False

    def do_quit(self, debugger: Debugger, rest: str) -> bool:
        raise Quit


Command = Callable[[Terminal, Debugger, str], bool]
COMMANDS: dict[str, Command] = {
    "break": Terminal.do_break, "b": Terminal.do_break, "delete": Terminal.do_delete, "breaks": Terminal.do_breaks,
    "step": Terminal.do_step, "s": Terminal.do_step, "next": Terminal.do_next, "n": Terminal.do_next,
    "finish": Terminal.do_finish, "f": Terminal.do_finish, "continue": Terminal.do_continue,
    "c": Terminal.do_continue, "run": Terminal.do_run, "print": Terminal.do_print, "p": Terminal.do_print,
    "where": Terminal.do_where, "bt": Terminal.do_where, "pose": Terminal.do_pose, "calib": Terminal.do_calib,
    "help": Terminal.do_help, "h": Terminal.do_help, "quit": Terminal.do_quit, "q": Terminal.do_quit,
}  # fmt: skip
