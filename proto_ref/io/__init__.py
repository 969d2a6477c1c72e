"""Files proto-ref writes and reads, safely (see ``write`` for the rules)."""

from .write import (EX_CANTCREAT, EX_IOERR, ProtoOutputError, clean_stale, is_set_folder,
                    preflight, preflight_dir, preflight_file, replaceable, resolve, set_members,
                    write_file, write_folder, write_many, write_set)

__all__ = ["EX_CANTCREAT", "EX_IOERR", "ProtoOutputError", "clean_stale", "is_set_folder",
           "preflight", "preflight_dir", "preflight_file", "replaceable", "resolve",
           "set_members", "write_file", "write_folder", "write_many",
           "write_set"]
