from ilcrun.cli import main

main()
