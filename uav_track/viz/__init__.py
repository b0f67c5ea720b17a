"""What a flight looks like: the MuJoCo scene and its frames (render, viewer, video), the
rendering backend (gl), and the figures with the logs they read (plots, figure_parts,
reward_figure, logs). Nothing is imported here, so choosing the GL backend loads no figures."""
