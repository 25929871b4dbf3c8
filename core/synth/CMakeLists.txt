# core/synth: filled by its issue.
