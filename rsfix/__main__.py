from rsfix.cli.main import run

run()
