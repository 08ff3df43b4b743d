// Compile check only: declarations written from the Unity Test Framework's public docs and
// signatures (com.unity.test-framework 1.1.x, the version Unity 2022.3 ships; it is a package,
// not in UnityCsReference); never shipped; proves nothing about Unity's behaviour. Only what the
// package's tests use, every body throwing. See ../../README.md.
// UnityTestAttribute derives from NUnit's CombiningStrategyAttribute in Unity; this stub assembly
// does not reference NUnit, so it derives from Attribute (the test code only applies it).
#pragma warning disable CS1591
using System;

namespace UnityEngine.TestTools
{
    [AttributeUsage(AttributeTargets.Method)]
    public class UnityTestAttribute : Attribute
    {
        public UnityTestAttribute() => throw new NotImplementedException("compile-check stub");
    }
}
