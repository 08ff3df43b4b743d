using System;
using System.Collections.Concurrent;
using System.Collections.Generic;
using System.Diagnostics;
using System.Globalization;
using System.Linq;
using System.Threading;
using System.Threading.Tasks;
using ProtoRes.Posing.Client;

namespace ProtoRes.Posing.Headless
{
    /// <summary>
    /// `drag`: a paced stream of requests through one <see cref="DragSession"/>, measured the
    /// way benchmarks/bench_serving.py measures the Python client: the clock is read just
    /// before Send(s), again when the answer to s arrives (in the Answered event), and only
    /// answered sequences count (skipped ones have no answer). Pacing: request k goes at
    /// start + k / hz, sleeping in between; then a half-close waits for the last answer.
    /// A short unmeasured drag first warms up the JIT and the connection.
    /// </summary>
    internal static class DragCommand
    {
        public static async Task<int> RunAsync(CommandLine options)
        {
            var hz = options.Number("hz", 120);
            var seconds = options.Number("seconds", 5);
            var path = options.Text("effectors", "examples/effectors.json");
            var joint = options.Text("joint", "rHand");
            var radius = options.Number("radius", 0.05);
            var refine = options.Integer("refine", 0);
            var warmup = options.Integer("warmup", 30);
            var asJson = options.Flag("json");
            var latenciesPath = options.Text("latencies", "");
            if (hz <= 0 || seconds <= 0 || radius < 0 || warmup < 0)
                throw new UsageException("--hz and --seconds must be > 0, --radius and --warmup >= 0");
            if (refine < -1 || refine > SolveSettings.MaxRefineIterations)
                throw new UsageException($"--refine {refine}: use -1 (off), 0 (server default) or 1..{SolveSettings.MaxRefineIterations}");
            var drag = new DragPath(EffectorFile.Read(path), joint, radius, hz);
            var clientOptions = Connection.ReadOptions(options);
            options.RejectUnknown();
            using var client = await Connection.OpenAsync(clientOptions).ConfigureAwait(false);
            var sessionOptions = new DragSessionOptions
            {
                DefaultOptions = new SolveSettings(returnGlobal: true, refineIterations: refine),
            };

            if (warmup > 0)
            {
                using var warm = client.StartDrag(sessionOptions);
                for (var k = 1; k <= warmup; k++)
                    await warm.WaitForAnswerAsync(warm.Send(drag.At(k)), TimeSpan.FromSeconds(30)).ConfigureAwait(false);
                await warm.CompleteAsync().ConfigureAwait(false);
            }

            var received = new ConcurrentQueue<(ulong Sequence, long At)>();
            var sentAt = new Dictionary<ulong, long>();
            using var session = client.StartDrag(sessionOptions);
            session.Answered += pose => received.Enqueue((pose.Sequence, Stopwatch.GetTimestamp()));
            Exception? fault = null;
            session.Faulted += error => fault = error;
            var start = Stopwatch.GetTimestamp();
            var end = start + (long)(seconds * Stopwatch.Frequency);
            ulong lastSent = 0;
            for (long k = 1; Stopwatch.GetTimestamp() < end; k++)
            {
                var effectors = drag.At(k);
                var before = Stopwatch.GetTimestamp();
                lastSent = session.Send(effectors);
                sentAt[lastSent] = before;
                var next = start + (long)(k * Stopwatch.Frequency / hz);
                var wait = next - Stopwatch.GetTimestamp();
                // Whole milliseconds, rounded up: Thread.Sleep truncates, which would send early
                // (Python's time.sleep, on the other side of the comparison, never wakes early).
                if (wait > 0)
                    Thread.Sleep((int)Math.Ceiling(wait * 1000.0 / Stopwatch.Frequency));
            }
            await session.CompleteAsync().ConfigureAwait(false);
            var counters = session.Counters;
            var latest = session.Latest;

            var latencies = received
                .Where(r => sentAt.ContainsKey(r.Sequence))
                .Select(r => (r.At - sentAt[r.Sequence]) * 1000.0 / Stopwatch.Frequency)
                .ToList();
            var summary = new LatencySummary(latencies);
            if (latenciesPath.Length > 0)  // one round trip per line, ms, in order of arrival (the benchmark pools runs)
                System.IO.File.WriteAllLines(latenciesPath, latencies.Select(v => v.ToString("R", CultureInfo.InvariantCulture)));
            var lastAnswered = latest?.Sequence ?? 0;
            if (asJson)
            {
                Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                    "{{\"client\": \"csharp\", \"hz\": {0}, \"seconds\": {1}, \"sent\": {2}, \"answered\": {3}, \"skipped\": {4}, " +
                    "\"dropped\": {5}, \"balanced\": {6}, \"last_sent\": {7}, \"last_answered\": {8}, \"measured\": {9}, " +
                    "\"p50_ms\": {10:F3}, \"p95_ms\": {11:F3}, \"p99_ms\": {12:F3}, \"max_ms\": {13:F3}, \"model_id\": \"{14}\"}}",
                    hz, seconds, counters.Sent, counters.Answered, counters.Skipped, counters.Dropped,
                    counters.IsBalanced ? "true" : "false", lastSent, lastAnswered, summary.Count,
                    summary.Percentile(50), summary.Percentile(95), summary.Percentile(99), summary.Percentile(100),
                    client.Info.ModelId));
            }
            else
            {
                Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                    "drag at {0} Hz for {1} s ({2} along a {3} m circle): model {4}", hz, seconds, joint, radius, client.Info.ModelId));
                Console.WriteLine($"  {counters}");
                Console.WriteLine($"  answered + skipped + dropped == sent: {counters.IsBalanced}; last answer is for sequence " +
                                  $"{lastAnswered} (last sent {lastSent})");
                Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                    "  round trip over {0} answers: p50 {1:F2} ms, p95 {2:F2} ms, p99 {3:F2} ms, max {4:F2} ms",
                    summary.Count, summary.Percentile(50), summary.Percentile(95), summary.Percentile(99), summary.Percentile(100)));
            }
            if (fault != null)
            {
                Console.Error.WriteLine($"protores-headless: the session faulted: {fault.Message}");
                return 1;
            }
            return counters.IsBalanced && lastAnswered == lastSent ? 0 : 1;
        }
    }
}
