"""The rllib command, a module per subcommand (HELP, add_arguments, run), and the generated reference."""
