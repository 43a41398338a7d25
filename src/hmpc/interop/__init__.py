"""hmpc beside the field's tools (issue 32): :mod:`hmpc.interop.stonesoup` converts to and
from Stone Soup (the optional ``[bench]`` extra, ``stonesoup==1.9.1``).
"""
