using System;
using System.Threading.Tasks;

namespace ProtoRes.Posing.Headless
{
    /// <summary>
    /// protores-headless: the engine-free client from a console, no Unity.
    ///
    ///   solve --server http://127.0.0.1:50051 --effectors examples/effectors.json [--refine N] [--format table|json] [--token T]
    ///   drag  --server http://127.0.0.1:50051 [--hz 120] [--seconds 5] [--effectors FILE] [--joint rHand]
    ///         [--radius 0.05] [--refine N] [--warmup 30] [--json] [--latencies FILE] [--token T]
    ///
    /// solve prints the pose in the server's frame (right-handed, Y up, metres; quaternions x y z w).
    /// drag moves one hand's position target along a circle (one turn per second) and prints the
    /// session's counters and the round trip from Send(s) to the arrival of the answer to s.
    /// </summary>
    internal static class Program
    {
        private const string Usage =
            "usage: protores-headless solve --server URL --effectors FILE [--refine N] [--format table|json] [--token T]\n" +
            "       protores-headless drag --server URL [--hz 120] [--seconds 5] [--effectors FILE] [--joint rHand]\n" +
            "                              [--radius 0.05] [--refine N] [--warmup 30] [--json] [--latencies FILE] [--token T]";

        private static async Task<int> Main(string[] args)
        {
            if (args.Length == 0 || args[0] == "-h" || args[0] == "--help")
            {
                Console.Error.WriteLine(Usage);
                return args.Length == 0 ? 2 : 0;
            }
            try
            {
                var options = CommandLine.Parse(args, 1);
                switch (args[0])
                {
                    case "solve":
                        return await SolveCommand.RunAsync(options).ConfigureAwait(false);
                    case "drag":
                        return await DragCommand.RunAsync(options).ConfigureAwait(false);
                    default:
                        Console.Error.WriteLine($"unknown command '{args[0]}'\n{Usage}");
                        return 2;
                }
            }
            catch (UsageException error)
            {
                Console.Error.WriteLine($"protores-headless: {error.Message}\n{Usage}");
                return 2;
            }
            catch (Exception error) when (error is Client.PoseServiceException || error is Client.ProtocolMismatchException ||
                                          error is EffectorFileException || error is InvalidOperationException)
            {
                Console.Error.WriteLine($"protores-headless: {error.Message}");
                return 1;
            }
        }
    }
}
