"""The input files a study is written in: protocol, rig and participant, and how they are read.

``yamlio`` reads YAML strictly (duplicate keys, anchors and tags refused) with each
node's line; ``strict`` and ``bounds`` are what every file model is built from;
``protocol/`` is the protocol language; ``rig`` and ``participant`` are the other two
files; ``files``, ``loader`` and ``registry`` read and cross-check them; ``schema``
and ``reference`` publish their JSON Schemas and reference pages.
"""
