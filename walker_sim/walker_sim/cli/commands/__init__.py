"""The `cpgwalk` subcommands, one module each: ``add_parser(sub)`` adds the command's
parser (its ``func`` default is the module's ``run``) and ``run(args)`` returns the exit
code. :data:`walker_sim.cli.main.COMMANDS` lists them in the order of ``--help``."""
