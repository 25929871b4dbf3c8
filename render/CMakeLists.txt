# render: filled by later issues.
