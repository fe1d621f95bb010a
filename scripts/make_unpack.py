"""Write src/flexspace/dynamics/_unpack.py (the arena's record views) after a change to the
record fields or specs in model/compiled.py."""

from flexspace.model.compiled import write_unpack

if __name__ == "__main__":
    write_unpack()
