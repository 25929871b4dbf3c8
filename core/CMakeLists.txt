# core: filled by later issues.
