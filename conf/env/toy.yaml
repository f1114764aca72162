# The deterministic 2-D test world shipped with the library (no simulator): use with task=toy_*.
name: toy
