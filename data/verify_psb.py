#!/usr/bin/env python3
"""Checks a downloaded Princeton Segmentation Benchmark zip: every mesh
listed in data/psb-meshes.sha256 (member name and SHA-256 of its bytes) must
be in the archive with that hash. The official archive also carries the
segmentations, so its own hash is printed for the record, not checked.

usage: verify_psb.py ARCHIVE.zip MANIFEST"""

import hashlib
import sys
import zipfile


def main(archive, manifest):
    expected = {}
    for line in open(manifest):
        digest, name = line.split(None, 1)
        expected[name.strip()] = digest
    with open(archive, "rb") as fh:
        print(f"{archive}: sha256 {hashlib.sha256(fh.read()).hexdigest()}")
    z = zipfile.ZipFile(archive)
    names = set(z.namelist())
    bad = []
    for name, digest in expected.items():
        if name not in names:
            bad.append(f"{name}: missing")
        elif hashlib.sha256(z.read(name)).hexdigest() != digest:
            bad.append(f"{name}: sha256 differs")
    for b in bad:
        print(f"{archive}: {b}", file=sys.stderr)
    if bad:
        print(f"{archive}: {len(bad)} of {len(expected)} meshes do not match {manifest}", file=sys.stderr)
        return 1
    print(f"{archive}: all {len(expected)} meshes verified")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
