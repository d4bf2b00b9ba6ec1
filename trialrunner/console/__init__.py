"""The operator console: what a study operator sees and presses during a live session.

Only this package and ``trialrunner/cli`` print or prompt. The engine runs in a
worker thread; the UI thread owns the terminal (it renders the live view and reads
keys); prompts between trials reach it through a queue (``bridge``), so nothing
else ever reads the terminal. The halt keys act directly from the key thread.
"""
