# core/prep: filled by its issue.
