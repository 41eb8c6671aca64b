"""Symbolic layer: builds RABBIT's dynamics, impact map, VHCs and HZD with CasADi and emits C.

Entry points: `rabbit_codegen.generate.generate(model, out_dir)` and `python -m rabbit_codegen`.
Importing the package itself loads nothing heavy: the runtime uses `rabbit_codegen.params`.
"""
