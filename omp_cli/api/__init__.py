"""What the commands share: options and errors, run folders, figures, the progress bar."""
