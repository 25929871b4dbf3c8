# core/zeroad: filled by its issue.
