# nn: filled by later issues.
