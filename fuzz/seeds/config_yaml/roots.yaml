data_dir: /x
export_roots: [/a, /b]
replay_roots: [/c]
render_threads: 4
