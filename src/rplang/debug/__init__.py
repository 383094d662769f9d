"""The debugger: ``rp debug FILE`` (a terminal command loop) and ``rp debug --dap`` (VS Code's protocol).

:mod:`rplang.debug.engine` decides where to stop and answers what the front
ends ask; :mod:`rplang.debug.terminal` and :mod:`rplang.debug.dap` are the
front ends. docs/debugging.md is the user's guide.
"""
