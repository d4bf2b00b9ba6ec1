"""A session: the plan's trials in order against one engine, every attempt kept.

``session`` runs the trials; ``conductor`` adds a format /2 protocol's steps, measures
and stopping rules on the session's hooks; ``answers`` says who answers a measure;
``assembly`` builds a runnable session from its files; ``resume`` re-opens an
interrupted one; ``reconnect`` brings a lost robot back between attempts.
"""
